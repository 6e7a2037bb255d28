# The same checks as .ci/run (ruff, ruff format, clang-format, mypy):
# `pip install pre-commit && pre-commit install`
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format --check --force-exclude
        language: system
        types: [python]
      - id: clang-format
        name: clang-format (vddo/core)
        entry: clang-format --dry-run -Werror
        language: system
        files: ^vddo/core/.*\.(cpp|hpp)$
      - id: mypy
        name: mypy (the public API, [tool.mypy] in pyproject.toml)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
