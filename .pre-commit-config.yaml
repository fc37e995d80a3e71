# pre-commit hooks (https://pre-commit.com): `pre-commit install` once, then ruff checks every commit.
# The rev is the ruff of requirements.txt (test/test_lint.py keeps the two equal). Only the linter:
# the code is not formatted with `ruff format`.
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff-check
