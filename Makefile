# railopt — set-up and batch targets. Every target installs what it needs first.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
RAILOPT := $(BIN)/railopt

.PHONY: install test test-slow run sweep sweep-quick baselines ci-fronts bench report clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV) || $(PY) -m virtualenv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,dask]"
	touch $(STAMP)

install: $(STAMP)

## make test: the default test run (fast; slow studies excluded)
test: install
	$(BIN)/python -m pytest -q

## make test-slow: the long studies marked slow
test-slow: install
	$(BIN)/python -m pytest -q -m slow

## make run: the main job on the shipped default study
run: install
	$(RAILOPT) run configs/modal_s4.yaml

PASSIVE := $(sort $(wildcard configs/passive_s*.yaml))
FS0 := $(filter-out $(PASSIVE),$(sort $(wildcard configs/*_s0.yaml)))
ACTIVE := $(filter-out $(PASSIVE) $(FS0),$(sort $(wildcard configs/*_s[0-9].yaml)))
LATERAL := $(sort $(wildcard configs/lateral_*.yaml))

## make sweep: every shipped study; passive first, then F&S0 of each strategy, then the rest
sweep: install
	@for f in $(PASSIVE) $(FS0) $(ACTIVE) $(LATERAL); do echo "== $$f"; $(RAILOPT) run $$f || exit 1; done

## make sweep-quick: the same order at a reduced population and generation count
sweep-quick: install
	@for f in $(PASSIVE) $(FS0) $(ACTIVE) $(LATERAL); do echo "== $$f"; \
	  $(RAILOPT) run $$f --pop 12 --gens 3 --out results/quick/$$(basename $$f .yaml) || exit 1; done

## make baselines: refresh the stored fronts CI compares against
baselines: install
	$(BIN)/python -m railopt.optimize.baselines refresh

## make bench: benchmark scripts that print ratios measured side by side
bench: install
	$(BIN)/python benchmarks/bench_evaluator.py

## make report: figures for every study in results/ and results/index.html
report: install
	$(RAILOPT) report results

clean:
	rm -rf $(VENV) *.egg-info .pytest_cache
