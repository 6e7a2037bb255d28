import numpy as np
import pytest

from vddo.reproduce import zda_interaction as zi


@pytest.fixture(scope="module")
def res():
    return zi.run()


def test_psw_restarts_after_every_release(res):
    rows = zi.after_release(res["P-SW"])
    assert len(rows) == 4
    for row in rows:
        assert row["max_omega_held"] < 0.01  # the person really stops it
        assert 0.0 <= row["recovery_s"] < 0.5  # back on the orbit within half a second
        assert row["max_omega_1s_after"] > 3.0  # it moves again


def test_vddo_ir_stopped_at_omega_zero_stays_stopped(res):
    for row in zi.after_release(res["VDDO-IR"]):
        assert row["max_omega_1s_after"] < 0.05
        assert np.isnan(row["recovery_s"]) or row["xi_at_release"] < zi.RECOVERED


def test_figures_written(res, tmp_path):
    paths = zi.figures(res, tmp_path)
    assert [p.name for p in paths] == ["zda_interaction_psw.png", "zda_interaction_restart.png"]
    from PIL import Image

    for p in paths:
        im = np.asarray(Image.open(p).convert("L"), float)
        assert im.std() > 10
