# pre-commit hooks: the checks of tests/test_lint.py, on the files of each commit.
# Install once per clone:  pip install pre-commit && pre-commit install
# Run on everything:       pre-commit run --all-files
# The ruff rev is the version pinned in pyproject.toml's test extra; keep the two equal.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
        args: [--fix]
      - id: ruff-format
  - repo: local
    hooks:
      - id: clang-format
        name: clang-format (core/, fmu/)
        language: system          # Debian's clang-format, the one .ci/run installs
        entry: clang-format -i --style=file
        files: ^(core|fmu)/.*\.(c|h)$
      - id: spdx
        name: SPDX licence line
        language: system
        entry: python tools/spdx.py
        pass_filenames: false
        files: \.(py|c|h)$
