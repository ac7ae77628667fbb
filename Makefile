# Two commands on a fresh clone: `make evaluate` (the main job) and `make test`.
# Each creates .venv and installs lipgym with its dev extra on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: evaluate envelope results push-benchmark curves plots train figures test lint bench clean
NPROC := $(shell nproc 2>/dev/null || echo 2)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

# the shipped checkpoints (checkpoints/*/) vs plan-only on every suite, 5 episodes per point
# (7.7 min on the 2 cores, each worker running the episodes of one agent and scenario at once on the
# batched vector env, docs/benchmarks.md#evaluation-through-the-vector-env); `make results` is the full
# evaluation behind docs/results.md
evaluate: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py --suite all --episodes 5 --push-episodes 8 --workers $(NPROC) \
		--json results/eval.json --csv results/eval.csv --plot results

EVAL := MUJOCO_GL=egl $(PY) evaluate.py --episodes 20 --workers $(NPROC)
# the envelope suites (past the prior's envelope: 0.7-1 m/s, sideways 0.3 m/s, turning 1 rad/s,
# ±3 cm floors, pushes at 0.5 m/s, PD gains -60 %, friction 0.2, two ticks of latency) on
# plan-only, the registered controller and the one registered before it (5-7 min each)
envelope: $(STAMP)
	$(EVAL) --plan-only --suite envelope --json docs/results/envelope_plan_only.json \
		--plot docs/figures/results/envelope-cadence
	$(EVAL) --plan-only --suite envelope --env-kwargs controller=sidestep \
		--json docs/results/envelope_plan_only_sidestep.json
# the suites of the stored reports: every suite, with the push sweeps at one instant of the gait
REPORT_SUITES := flat,speed,push-fixed-phase,mismatch,rough
ABLATIONS := checkpoints/ablations/scratch checkpoints/ablations/no-plan-reward
# the full 20-episode evaluations, learning curves and push traces behind docs/results.md
# (hours on 2 cores); every command writes the report and the figures the docs cite
results: $(STAMP)
	$(EVAL) checkpoints/residual-ppo-dcm4 --suite $(REPORT_SUITES) --json docs/results/shipped_dcm4.json \
		--csv docs/results/shipped_dcm4.csv --plot docs/figures/results/shipped-dcm4
	$(EVAL) checkpoints/ablations/residual-ppo-step-adjust --suite $(REPORT_SUITES) \
		--json docs/results/shipped_step_adjust.json --csv docs/results/shipped_step_adjust.csv \
		--plot docs/figures/results/shipped-step-adjust
	$(EVAL) checkpoints/residual-ppo --suite $(REPORT_SUITES) --json docs/results/eval.json \
		--csv docs/results/eval.csv --plot docs/figures/results
	$(EVAL) $(ABLATIONS) --suite push-fixed-phase,mismatch,flat --json docs/results/ablations.json \
		--csv docs/results/ablations.csv --plot docs/figures/results/ablations
	$(EVAL) checkpoints/residual-ppo --suite push-fixed-phase,flat,speed,mismatch \
		--env-kwargs controller=step-adjust --json docs/results/step_adjust.json \
		--csv docs/results/step_adjust.csv --plot docs/figures/results/step-adjust
	$(EVAL) checkpoints/residual-ppo --no-own-baseline --suite push-fixed-phase \
		--env-kwargs controller=step-adjust controller.step_adjust.step_timing=true \
		--json docs/results/step_timing.json
	$(EVAL) checkpoints/residual-ppo --no-own-baseline --suite push-fixed-phase \
		--env-kwargs controller=step-timing --json docs/results/step_timing_sagittal.json
	$(EVAL) checkpoints/ablations/residual-ppo-step-adjust --no-own-baseline --suite push-fixed-phase \
		--env-kwargs controller=step-timing-dcm4 --json docs/results/dcm_gain4_push.json
	$(EVAL) checkpoints/ablations/hybrid-timing --suite $(REPORT_SUITES) --json docs/results/hybrid_timing.json \
		--csv docs/results/hybrid_timing.csv --plot docs/figures/results/hybrid-timing
	$(EVAL) checkpoints/ablations/hybrid-timing --no-own-baseline \
		--suite push-fixed-phase,flat,speed,mismatch --json docs/results/hybrid_timing_steps_only.json \
		--env-kwargs residual_scale=0.0
	$(EVAL) checkpoints/ablations/hybrid-timing --no-own-baseline --suite push-fixed-phase \
		--json docs/results/hybrid_timing_joints_only.json \
		--env-kwargs plan_step_scale=0.0 plan_zmp_scale=0.0
	$(EVAL) checkpoints/ablations/plan-timing --suite $(REPORT_SUITES) --json docs/results/plan_timing.json \
		--csv docs/results/plan_timing.csv --plot docs/figures/results/plan-timing
	$(EVAL) --plan-only --suite flat,speed,mismatch,rough \
		--json docs/results/walk_suites_cross_over.json
	$(EVAL) --plan-only --suite flat,speed,mismatch,rough --env-kwargs controller=quick-recovery \
		--json docs/results/walk_suites_quick_recovery.json
	$(EVAL) --plan-only --suite flat,speed,mismatch,rough --env-kwargs controller=classic \
		--json docs/results/walk_suites_classic.json
	$(MAKE) push-benchmark
	$(MAKE) curves
	for d in left:8 right:10 forward:12 backward:12; do \
		MUJOCO_GL=egl $(PY) -m agents.tools.push_trace checkpoints/residual-ppo \
			--direction $${d%%:*} --impulse $${d##*:} \
			--out docs/figures/results/push_trace_$${d%%:*}_$${d##*:}.png; \
	done
	cp docs/results/eval.json checkpoints/residual-ppo/eval.json
	cp docs/results/shipped_dcm4.json checkpoints/residual-ppo-dcm4/eval.json

# the push benchmark (random phase and direction, paired draws, 24 episodes per level) on the
# shipped policy with both baselines, on the from-scratch ablation, and standing (0 m/s)
push-benchmark: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/residual-ppo-dcm4 --suite push --workers $(NPROC) \
		--json docs/results/push_benchmark.json --plot docs/figures/results/push-benchmark
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/scratch --suite push --workers $(NPROC) \
		--json docs/results/push_benchmark_scratch.json \
		--plot docs/figures/results/push-benchmark-scratch
	MUJOCO_GL=egl $(PY) evaluate.py --suite push --push-speed 0 --workers $(NPROC) \
		--json docs/results/push_benchmark_standing.json
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --workers $(NPROC) \
		--env-kwargs controller=recovery --json docs/results/push_benchmark_recovery.json \
		--plot docs/figures/results/push-benchmark-recovery
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --push-speed 0 --workers $(NPROC) \
		--env-kwargs controller=recovery --json docs/results/push_benchmark_recovery_standing.json
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --workers $(NPROC) \
		--env-kwargs controller=quick-recovery \
		--json docs/results/push_benchmark_quick_recovery.json \
		--plot docs/figures/results/push-benchmark-quick-recovery
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --push-speed 0 --workers $(NPROC) \
		--env-kwargs controller=quick-recovery \
		--json docs/results/push_benchmark_quick_recovery_standing.json
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --workers $(NPROC) \
		--env-kwargs controller=quick-recovery controller.recovery.stop_and_stand=true \
		--json docs/results/push_benchmark_stop_and_stand.json
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --workers $(NPROC) \
		--json docs/results/push_benchmark_cross_over.json \
		--plot docs/figures/results/push-benchmark-cross-over
	MUJOCO_GL=egl $(PY) evaluate.py --plan-only --suite push --push-speed 0 --workers $(NPROC) \
		--json docs/results/push_benchmark_cross_over_standing.json

# the learning curves of the kept checkpoints (each beside plan-only on its evaluation episodes)
curves: $(STAMP)
	$(PY) -m agents.tools.curves checkpoints/residual-ppo-dcm4 \
		--labels "residual-ppo-dcm4: fine-tuned on step-timing-dcm4" \
		--plan-only --out docs/figures/results/shipped-dcm4/learning_curve.png
	$(PY) -m agents.tools.curves checkpoints/ablations/hybrid-timing \
		--labels "hybrid-timing: hybrid action on step-timing" --plan-only \
		--out docs/figures/results/hybrid-timing/learning_curve.png
	$(PY) -m agents.tools.curves checkpoints/ablations/plan-timing \
		--labels "plan-timing: footstep/ZMP action on step-timing" --plan-only \
		--out docs/figures/results/plan-timing/learning_curve.png
	$(PY) -m agents.tools.curves checkpoints/residual-ppo $(ABLATIONS) \
		--labels "residual-ppo (joint residual)" "scratch (prior=none)" \
		"no-plan-reward (residual, no plan reward)" --plan-only --each \
		--out docs/figures/results/learning_curves.png --json docs/results/curves.json

# the plots of the stored reports, drawn again without running an episode
PLOTS := shipped_dcm4:shipped-dcm4 shipped_step_adjust:shipped-step-adjust eval:. \
	ablations:ablations step_adjust:step-adjust hybrid_timing:hybrid-timing \
	plan_timing:plan-timing eval_1M:residual-1M plan_action:plan-action hybrid:hybrid \
	hybrid_warm:hybrid-warm hybrid_vel:hybrid-vel residual_step_adjust:residual-step-adjust
plots: $(STAMP)
	for p in $(PLOTS); do \
		$(PY) -m agents.evaluation.report docs/results/$${p%%:*}.json \
			--plot docs/figures/results/$${p##*:}; \
	done

train: $(STAMP)
	$(PY) train.py

figures: $(STAMP)
	MUJOCO_GL=egl $(PY) -m lipgym.figures --out docs/figures

test: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	MUJOCO_GL=egl $(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	$(PY) benchmarks/bench_lip.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .ruff_cache
