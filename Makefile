# Two commands do everything on a fresh machine: `make test` and `make report`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
REPORT_STAMP := $(VENV)/.installed-report
comma := ,

.PHONY: test report bench lint clean

# Re-install only when the project's metadata changes. `make report` needs only the
# `report` extra, `make test` both. uv installs the environment in about 3 s where pip
# takes 24 s here (uv is itself installed by pip, 2 s); it is given pip's own package
# sources (tools/uv_args.py), so both resolve the same versions, and pip does the install
# wherever uv cannot. Byte-compiling: compileall on every core, skipping the files no run
# imports (tests shipped inside packages, pip's own); it stays because where
# PYTHONDONTWRITEBYTECODE is set every process would compile its imports again (2.5 s
# each). compileall's status is ignored: a file it cannot compile (a package's Python 2
# example) is one no run imports.
NO_PYC := /tests?/|/_vendor/|/(pip|setuptools)/
define install
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	{ $(BIN)/python -m pip install --quiet "uv>=0.13,<1" && \
	  $(BIN)/uv pip install --quiet --python $(BIN)/python $$($(BIN)/python tools/uv_args.py) \
	    -e ".[$(1)]"; } || \
	  $(BIN)/python -m pip install --quiet --no-compile -e ".[$(1)]"
	$(BIN)/python -m compileall -q -j 0 -x '$(NO_PYC)' $(VENV)/lib > /dev/null || true
endef

# The project's own modules, likewise: where PYTHONDONTWRITEBYTECODE is set, every process
# the tests and the report start (about 200) would otherwise compile the ones it imports
# again. Cheap when nothing changed: compileall skips what is up to date.
own_pyc = $(BIN)/python -m compileall -q -j 0 roundoff tests examples benchmarks tools > /dev/null

$(STAMP): pyproject.toml
	$(call install,report$(comma)dev)
	touch $(STAMP) $(REPORT_STAMP)

$(REPORT_STAMP): pyproject.toml
	$(call install,report)
	touch $(REPORT_STAMP)

# mypy's cache speeds a second run; on a fresh clone (no cache yet) `make test` has mypy
# write none (5 s of its 30 s there), while `make lint` always keeps one.
MYPY_CACHE := .mypy_cache

lint: $(STAMP)
	$(BIN)/ruff check roundoff tests benchmarks examples tools
	$(BIN)/ruff format --check roundoff tests benchmarks examples tools
	$(BIN)/mypy --cache-dir $(MYPY_CACHE)
	$(BIN)/lint-imports --no-cache

# The kernels compile (two processes) while the linters run; the tests then load them
# (warmed here, so pytest's own warm-up, tests/conftest.py, is skipped).
test: $(STAMP)
	$(own_pyc)
	$(BIN)/python -c "from roundoff.harness.run import warm_in_processes as w; w(2)" & warm=$$!; \
	$(MAKE) --no-print-directory lint MYPY_CACHE=$(if $(wildcard .mypy_cache),.mypy_cache,/dev/null); \
	lint=$$?; wait $$warm; test $$lint -eq 0
	ROUNDOFF_NO_WARMUP=1 $(BIN)/python -m pytest -q

report: $(REPORT_STAMP)
	$(own_pyc)
	$(BIN)/roundoff report --out reports
	$(BIN)/roundoff errors --out reports/errors

bench: $(STAMP)
	$(BIN)/python -m pytest benchmarks -q --benchmark-columns=min,median,ops --benchmark-sort=name

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache .hypothesis
