# mpsmpi — set-up, runs, tests, validation and benchmarks.
# Every target that needs Python sets up first (idempotent, see tools/setup.sh).

NP      ?= 2
PY      := .venv/bin/python
SCENE   ?= jobs/dam_break.toml
STAMP   := .venv/.mpsmpi-installed

# Running OpenMPI as root on a 2-core machine: allow root, oversubscribe,
# shared-memory transport only (silences OpenMPI 5's TCP pairing warning).
export OMPI_ALLOW_RUN_AS_ROOT := 1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM := 1
export OMPI_MCA_btl := ^tcp
export OMPI_MCA_rmaps_base_oversubscribe := 1
export PRTE_MCA_rmaps_default_mapping_policy := :oversubscribe
export OMP_NUM_THREADS := 1
MPIRUN  := mpirun -n $(NP) --oversubscribe

.PHONY: setup run test test-fast test-serial test-mpi validate bench check clean study stress

setup: $(STAMP)

$(STAMP): pyproject.toml tools/setup.sh
	bash tools/setup.sh

run: setup
	$(MPIRUN) $(PY) -m mpi4py -m mpsmpi run $(SCENE) --overwrite

check: setup
	$(PY) -m mpsmpi check $(SCENE)

# collective logic that depends on where the data are (a slab with no fluid surface) on 3 and 4 ranks
MANY_RANK_TESTS := tests/test_parallel.py tests/test_bisection.py -k "slab_without_surface or reducer or bisection or interface_depth_read_off"

test: setup
	$(PY) -m pytest -q --color=no
	timeout 1200 $(MPIRUN) bash tools/mpi_pytest.sh -q
	for n in 3 4; do timeout 600 mpirun -n $$n --oversubscribe bash tools/mpi_pytest.sh -q $(MANY_RANK_TESTS) || exit $$?; done

# the edit loop: every test not marked slow (a test over ~3 s is marked `slow`), serial and MPI
test-fast: setup
	$(PY) -m pytest -q --color=no -m "not slow"
	timeout 600 $(MPIRUN) bash tools/mpi_pytest.sh -q -m "mpi and not slow"

test-serial: setup
	$(PY) -m pytest -q --color=no

test-mpi: setup
	timeout 1200 $(MPIRUN) bash tools/mpi_pytest.sh -q
	for n in 3 4; do timeout 600 mpirun -n $$n --oversubscribe bash tools/mpi_pytest.sh -q $(MANY_RANK_TESTS) || exit $$?; done

validate: setup
	$(PY) -m mpsmpi.harness.validate --np $(NP)

# BENCH: extra options of mpsmpi.harness.bench, e.g. BENCH=--big (adds the 1e6-particle case), BENCH=--no-surface
bench: setup
	$(PY) -m mpsmpi.harness.bench --np $(NP) $(BENCH)

# every hard scene in jobs/hard/ -> results/stress/summary.json (a report: exit 0 even if cases fail)
stress: setup
	$(PY) -m mpsmpi.harness.stress --np $(NP)

# A parameter study (jobs/studies/$(STUDY).toml): every point not done yet as its own mpirun job,
# then the analysis (results/studies/$(STUDY)/report.md). Re-running skips complete points.
# NP given on the command line overrides the study's np; QUICK=1 runs its [quick] variant;
# BATCH=N runs up to N points of one rank count in one job (the start-up paid once per job).
STUDY_FLAGS = $(if $(QUICK),--quick) $(if $(filter command line environment,$(origin NP)),--np $(NP)) $(if $(BATCH),--batch $(BATCH))
study: setup
	@test -n "$(STUDY)" || { echo "usage: make study STUDY=<name> [NP=2] [QUICK=1] [BATCH=8]; studies:" \
	  $(basename $(notdir $(wildcard jobs/studies/*.toml))); exit 2; }
	$(PY) -m mpsmpi campaign jobs/studies/$(STUDY).toml $(STUDY_FLAGS); rc=$$?; \
	  [ $$rc -eq 2 ] && exit 2; \
	  $(PY) -m analysis.study jobs/studies/$(STUDY).toml $(if $(QUICK),--quick) || exit $$?; exit $$rc

clean:
	rm -rf results .pytest_cache
