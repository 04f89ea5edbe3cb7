# Conda environment equivalent to the project's venv (used with --use-conda;
# the default run uses the venv that `make reproduce` creates).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
