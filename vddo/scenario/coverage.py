"""Variants of the shipped examples that reach the scenario keys no example uses, for the
generated reference (:mod:`vddo.scenario.reference`)."""

# variants of shipped examples that reach the keys no example uses ("key!" replaces a table,
# None removes it, other tables merge)
COVERAGE = {
    "planar3_joint_spiric": [
        {
            "nullspace!": {"type": "energy", "potential": "joint", "period": 3.0, "H_d": 1.0},
            "orbit": None,
            "law": None,
        },
        {
            "orbit!": {
                "type": "formula",
                "formula": "theta_bar**2 + omega_bar**2 - 1",
                "extent": 2.0,
                "theta_c": 0.0,
                "omega_c": 0.0,
            },
            "law!": {"type": "vddo_ir", "w_u": 0.01, "gain": "constant", "K_omega": 10.0},
            "constraint_controller!": {"omega_x": 20.0, "zeta": 1.0},
            "simulation": {
                "substeps": 2,
                "v0": [0.0, 0.0, 0.0],
                "predict": True,
                "saturate": True,
                "noise_std": 0.0,
                "seed": 0,
                "incomputable": "hold",
                "hold": [{"t_start": 1.0, "t_end": 2.0, "joints": ["joint1"], "omega": 100.0}],
                "external": [{"t_start": 0.5, "t_end": 0.6, "tau": [1.0, 0.0, 0.0]}],
                "plant": {"inertia_scale": 1.0, "viscous": 0.0, "coulomb": 0.0, "eps": 0.01},
            },
            "controller": {
                "inertia_scale": 1.0,
                "friction_compensation": {"viscous": 0.0, "coulomb": 0.0, "eps": 0.01},
            },
            "robot": {"locked_joints": {}, "ee_frame": "ee", "q_default": [0.0, 0.0, 0.0]},
        },
        {"orbit!": {"type": "ellipse", "a": 1.0, "b": 0.8}, "law!": {"type": "vddo"}},
        {"orbit!": {"type": "superellipse", "n": 4.0}},
        {
            "orbit!": {
                "type": "fourier",
                "cosine": [1.0, 0.0, 0.1],
                "sine": [0.0, 0.0],
                "alpha_theta": 2.0,
                "alpha_omega": 0.5,
            }
        },
        {
            "robot!": {
                "urdf": "../urdf/planar_3dof.urdf",
                "package_dirs": ["../urdf"],
                "mimic": False,
            }
        },
        {
            "nullspace!": {
                "type": "energy",
                "potential": "joint",
                "k_n": 5.0,
                "d_n": 8.0,
                "H_d": 1.0,
                "q_d": [0.0, 0.0, 0.0],
                "coupling": True,
            },
            "orbit": None,
            "law": None,
        },
        {
            "constraint": [
                {"type": "joints", "joints": "*", "except": ["joint1"], "targets": [0.0, 0.0]}
            ],
            "output": {},
        },
    ],
    "planar3_data_orbit": [
        {
            "orbit": {
                "order": 6,
                "alpha_theta": 1.9,
                "alpha_omega": 0.48,
                "theta_c": -0.16,
                "omega_c": 0.0,
            }
        }
    ],
    "ur10_joint_circle": [
        {
            "robot": {"name": "talos_arm", "q_default": None},
            "constraint": [
                {
                    "type": "position",
                    "frame": "gripper_left_base_link",
                    "axis": "x",
                    "target": 0.178,
                },
                {
                    "type": "angle",
                    "frame": "gripper_left_base_link",
                    "target": 1.151,
                    "axis": "y",
                    "zero": "z",
                    "frame_axis": "x",
                },
                {
                    "type": "joints",
                    "joints": [
                        "arm_left_3_joint",
                        "arm_left_5_joint",
                        "arm_left_6_joint",
                        "arm_left_7_joint",
                    ],
                },
            ],
            "nullspace!": {
                "type": "energy",
                "potential": "task",
                "k_n": 1.0,
                "d_n": 1.0,
                "H_d": 0.1,
                "task": {"type": "position", "axis": "z", "target": 0.0},
            },
            "orbit": None,
            "law": None,
        },
        {
            "robot": {
                "name": "talos",
                "fixed_base": True,
                "base_pose": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                "q_default": None,
            },
            "constraint": [{"type": "joints", "joints": "*", "except": ["arm_left_1_joint"]}],
            "nullspace": {
                "type": "phase",
                "coordinate": {"type": "joint", "joint": "arm_left_1_joint"},
            },
        },
    ],
    "planar3_table_near": [
        {
            "simulation": {
                "mujoco": {"armature": 0.0, "damping": [0.1, 0.1, 0.1], "frictionloss": 0.0},
                "obstacle": [
                    {"type": "plane", "position": [0.0, 0.0, 0.0], "normal": [0.0, 0.0, 1.0]},
                    {
                        "type": "box",
                        "size": [0.1, 0.1, 0.1],
                        "position": [0.0, 0.5, 0.0],
                        "quaternion": [0.0, 0.0, 0.0, 1.0],
                    },
                ],
            }
        }
    ],
    "ur5_vertical_orientation": [
        {
            "constraint": [
                {"type": "position", "axis": "x", "target": 0.6},
                {"type": "position", "axis": "y", "target": 0.11},
                {"type": "axis", "frame_axis": "z", "direction": [0.0, 0.0, -1.0]},
                {"type": "angle", "axis": "z", "zero": "-y", "frame_axis": "x"},
            ]
        }
    ],
}
