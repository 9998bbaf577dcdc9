# Two commands do everything on a fresh machine: `make test` and `make report`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test report bench lint clean

# Re-install only when the project's metadata changes. The venv's own pip (Python 3.11's
# is 22.3 or later) installs an editable pyproject project; upgrading it cost 3 s of every
# fresh `make test`. (Byte-compiling on install stays:
# where PYTHONDONTWRITEBYTECODE is set, every process would compile its imports again.)
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e ".[report,dev]"
	touch $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check roundoff tests benchmarks examples
	$(BIN)/ruff format --check roundoff tests benchmarks examples
	$(BIN)/mypy
	$(BIN)/lint-imports --no-cache

# The kernels compile (two processes) while the linters run; the tests then load them
# (warmed here, so pytest's own warm-up, tests/conftest.py, is skipped).
test: $(STAMP)
	$(BIN)/python -c "from roundoff.harness.run import warm_in_processes as w; w(2)" & warm=$$!; \
	$(MAKE) --no-print-directory lint; lint=$$?; wait $$warm; test $$lint -eq 0
	ROUNDOFF_NO_WARMUP=1 $(BIN)/python -m pytest -q

report: $(STAMP)
	$(BIN)/roundoff report --out reports
	$(BIN)/roundoff errors --out reports/errors

bench: $(STAMP)
	$(BIN)/python -m pytest benchmarks -q --benchmark-columns=min,median,ops --benchmark-sort=name

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
