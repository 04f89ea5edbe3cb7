# The two commands of the README:
#   make reproduce   set up .venv and run the full reproduction (snakemake, local, embedded MLflow)
#   make test        set up .venv and run the test suite (what CI runs)
SHELL := /bin/bash
VENV  := .venv
RUN   := PATH="$(CURDIR)/$(VENV)/bin:$$PATH" TQDM_MININTERVAL=30
PYTEST_ARGS ?= -m "not slow"
SNAKEMAKE_ARGS ?=

.PHONY: constraints setup reproduce test test-all ci-workflow lint mlflow-ui mlflow-check clean-results slurm-up slurm-down readme

setup:
	bash workflow/scripts/bootstrap.sh

# Refresh constraints.txt from the venv (after upgrading a package and a passing `make test`).
constraints: setup
	{ sed -n '1,3p' constraints.txt; $(VENV)/bin/python -m pip freeze --exclude-editable; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

reproduce: setup
	$(RUN) snakemake $(SNAKEMAKE_ARGS)

test: setup
	$(RUN) python -m pytest $(PYTEST_ARGS)

test-all: setup
	$(RUN) python -m pytest

ci-workflow: setup
	$(RUN) snakemake --workflow-profile workflow/profiles/ci $(SNAKEMAKE_ARGS)

lint: setup
	$(RUN) ruff check .
	$(RUN) ruff format --check .
	$(RUN) snakemake --lint

# prints the model-training URL and each study's cells view and table, then serves the store on port 5000
mlflow-ui: setup
	$(RUN) python -m lfd.mlflow_server --backend-store-uri sqlite:///results/mlflow.db --port 5000

# MLFLOW_CHECK_ARGS=--publish first writes the study pages of a store logged before they existed (tags only)
mlflow-check: setup
	$(RUN) python workflow/scripts/mlflow_check.py $(MLFLOW_CHECK_ARGS)

clean-results:
	rm -rf results/* .snakemake && git checkout -- results/README.md

slurm-up:
	bash workflow/scripts/slurm_sandbox.sh start

slurm-down:
	bash workflow/scripts/slurm_sandbox.sh stop

readme: setup
	$(RUN) python workflow/scripts/bad_input_table.py
	$(RUN) python workflow/scripts/update_readme.py

# Where the reproduction's time goes (per study and stage, measured per-job overhead, critical
# path on 2 cores) from Snakemake's benchmark files; PROFILE_ARGS="--out results/profile.md" saves it
.PHONY: profile bench-quick
profile: setup
	$(RUN) python workflow/scripts/profile_reproduction.py --results results $(PROFILE_ARGS)

# One short cell per world and one sculpting cell, as ratios against benchmarks/reference_quick.json
bench-quick: setup
	$(RUN) python benchmarks/quick.py $(BENCH_ARGS)
