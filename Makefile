# railopt — set-up and batch targets. Every target installs what it needs first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
RAILOPT := $(BIN)/railopt

.PHONY: install test test-slow run search sweep sweep-quick baselines ci-fronts bench profile report clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV) || $(PY) -m virtualenv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,dask]"
	$(BIN)/python -m railopt.fast.warmup
	touch $(STAMP)

install: $(STAMP)

## make test: the default test run (fast; slow studies excluded)
test: install
	$(BIN)/python -m pytest -q

## make test-slow: the long studies marked slow
test-slow: install
	$(BIN)/python -m pytest -q -m slow

## make run: the main job on the shipped default study (criteria refined); its references (passive_s4,
## F&S0 = modal_s0, passive_s0) are computed into results/ when missing
run: install
	$(RAILOPT) run configs/modal_s4.yaml

## make search: the exhaustive network searches (passive, then modal skyhook criterion I)
search: install
	$(RAILOPT) search configs/search_passive.yaml
	$(RAILOPT) search configs/search_modal.yaml

## make sweep: every shipped study (configs/*.yaml with free parameters); passive first, then F&S0
## of each strategy, then the other vertical studies, then lateral, so that references exist
sweep: install
	$(RAILOPT) sweep configs

## make sweep-quick: the same order at pop 12, 3 generations, under results/quick (references from there)
sweep-quick: install
	$(RAILOPT) sweep configs --quick --out results/quick

## make baselines: refresh the stored fronts CI compares against (results/baselines/)
baselines: install
	$(BIN)/python -m railopt.optimize.baselines refresh

## make ci-fronts: short fixed-seed runs compared with results/baselines/ (exit 1 on a regression)
ci-fronts: install
	$(BIN)/python -m railopt.optimize.baselines check

## make bench: benchmark scripts that print ratios measured side by side
bench: install
	$(BIN)/python benchmarks/bench_evaluator.py
	$(BIN)/python benchmarks/bench_scenarios.py

## make profile: where an evaluation and a run spend their time (stages of the compiled kernel, pymoo, files)
profile: install
	$(BIN)/python benchmarks/profile_stages.py

## make report: figures for every study in results/ and results/index.html
report: install
	$(RAILOPT) report results

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
