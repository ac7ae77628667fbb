# Two commands on a fresh clone: `make evaluate` (the main job) and `make test`.
# Each creates .venv and installs lipgym with its dev extra on first use.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: evaluate results train figures test lint bench clean
NPROC := $(shell nproc 2>/dev/null || echo 2)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $(STAMP)

# the shipped residual (checkpoints/) vs plan-only on every suite, 5 episodes per point
# (a few minutes); `make results` is the full 20-episode evaluation behind docs/results.md
evaluate: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py --suite all --episodes 5 --workers $(NPROC) \
		--json results/eval.json --csv results/eval.csv --plot results

ABLATIONS := checkpoints/ablations/scratch checkpoints/ablations/no-plan-reward
# the step adjustment with session 8's step timing along the heading (docs/walking.md)
TIMING := controller.step_adjust.enabled=true controller.step_adjust.step_timing=true \
	controller.step_adjust.timing_lateral=false
results: $(STAMP)
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/residual-ppo-dcm4 --suite all --episodes 20 \
		--workers $(NPROC) --json docs/results/shipped_dcm4.json \
		--csv docs/results/shipped_dcm4.csv --plot docs/figures/results/shipped-dcm4
	$(PY) -m agents.tools.curves checkpoints/residual-ppo-dcm4 \
		--labels "shipped (session 11): fine-tune on adjust+timing+DCM gain 4" \
		--plan-only --out docs/figures/results/shipped-dcm4/learning_curve.png
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/residual-ppo-step-adjust --suite all \
		--episodes 20 --workers $(NPROC) --json docs/results/shipped_step_adjust.json \
		--csv docs/results/shipped_step_adjust.csv --plot docs/figures/results/shipped-step-adjust
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/residual-ppo checkpoints/ablations/residual-300k \
		--suite all --episodes 20 \
		--workers $(NPROC) --json docs/results/eval.json --csv docs/results/eval.csv \
		--plot docs/figures/results
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/residual-1M --suite all --episodes 20 \
		--workers $(NPROC) --json docs/results/eval_1M.json --csv docs/results/eval_1M.csv \
		--plot docs/figures/results/residual-1M
	MUJOCO_GL=egl $(PY) evaluate.py $(ABLATIONS) --suite push,mismatch,flat --episodes 20 \
		--workers $(NPROC) --json docs/results/ablations.json --csv docs/results/ablations.csv \
		--plot docs/figures/results/ablations
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/plan-action --suite push,flat --episodes 20 \
		--workers $(NPROC) --json docs/results/plan_action.json --csv docs/results/plan_action.csv \
		--plot docs/figures/results/plan-action
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid checkpoints/residual-ppo \
		--suite all --episodes 20 --workers $(NPROC) --json docs/results/hybrid.json \
		--csv docs/results/hybrid.csv --plot docs/figures/results/hybrid
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-warm checkpoints/residual-ppo \
		--suite all --episodes 20 --workers $(NPROC) --json docs/results/hybrid_warm.json \
		--csv docs/results/hybrid_warm.csv --plot docs/figures/results/hybrid-warm
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-vel \
		--suite all --episodes 20 --workers $(NPROC) --json docs/results/hybrid_vel.json \
		--csv docs/results/hybrid_vel.csv --plot docs/figures/results/hybrid-vel
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/residual-ppo --suite push,flat,speed,mismatch \
		--episodes 20 --workers $(NPROC) --env-kwargs controller.step_adjust.enabled=true \
		--json docs/results/step_adjust.json --csv docs/results/step_adjust.csv \
		--plot docs/figures/results/step-adjust
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/joint-step-adjust \
		--suite push,flat,speed,mismatch --episodes 20 --workers $(NPROC) \
		--env-kwargs controller.step_adjust.enabled=true --json docs/results/joint_step_adjust.json \
		--csv docs/results/joint_step_adjust.csv --plot docs/figures/results/joint-step-adjust
	for t in "" "_sagittal"; do \
		MUJOCO_GL=egl $(PY) evaluate.py checkpoints/residual-ppo --no-step-adjust-baseline \
			--suite push --episodes 20 --workers $(NPROC) --env-kwargs \
			controller.step_adjust.enabled=true controller.step_adjust.step_timing=true \
			$$([ -n "$$t" ] && echo controller.step_adjust.timing_lateral=false) \
			--json docs/results/step_timing$$t.json; \
	done
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/residual-step-adjust \
		checkpoints/ablations/hybrid-warm --no-step-adjust-baseline --suite push --episodes 20 \
		--workers $(NPROC) --env-kwargs $(TIMING) --json docs/results/step_timing_ablations.json
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-vel checkpoints/ablations/hybrid \
		--no-step-adjust-baseline --suite push --episodes 20 --workers $(NPROC) \
		--env-kwargs $(TIMING) --json docs/results/step_timing_hybrids.json
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-warm --no-step-adjust-baseline \
		--suite flat,speed,mismatch,rough --episodes 20 --workers $(NPROC) \
		--env-kwargs $(TIMING) --json docs/results/step_timing_hybrid_warm_walk.json
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-timing --suite all --episodes 20 \
		--workers $(NPROC) --json docs/results/hybrid_timing.json \
		--csv docs/results/hybrid_timing.csv --plot docs/figures/results/hybrid-timing
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-timing --no-step-adjust-baseline \
		--suite push,flat,speed,mismatch --episodes 20 --workers $(NPROC) \
		--json docs/results/hybrid_timing_steps_only.json --env-kwargs residual_scale=0.0
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/hybrid-timing --no-step-adjust-baseline \
		--suite push --episodes 20 --workers $(NPROC) --json docs/results/hybrid_timing_joints_only.json \
		--env-kwargs plan_step_scale=0.0 plan_zmp_scale=0.0
	$(PY) -m agents.tools.curves checkpoints/ablations/hybrid-timing \
		--labels "hybrid on the step adjustment + timing, warm from the 300k joint" --plan-only \
		--out docs/figures/results/hybrid-timing/learning_curve.png
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/plan-timing --suite all --episodes 20 \
		--workers $(NPROC) --json docs/results/plan_timing.json \
		--csv docs/results/plan_timing.csv --plot docs/figures/results/plan-timing
	$(PY) -m agents.tools.curves checkpoints/ablations/plan-timing \
		--labels "footstep/ZMP action from zero on the step adjustment + timing" --plan-only \
		--out docs/figures/results/plan-timing/learning_curve.png
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/residual-ppo-step-adjust --no-step-adjust-baseline \
		--suite push --episodes 20 --workers $(NPROC) \
		--env-kwargs $(TIMING) controller.stabilizer.dcm_gain=4.0 \
		--json docs/results/dcm_gain4_push.json
	MUJOCO_GL=egl $(PY) evaluate.py checkpoints/ablations/residual-step-adjust --suite all \
		--episodes 20 --workers $(NPROC) --json docs/results/residual_step_adjust.json \
		--csv docs/results/residual_step_adjust.csv \
		--plot docs/figures/results/residual-step-adjust
	$(PY) -m agents.tools.curves checkpoints/residual-ppo checkpoints/ablations/residual-1M $(ABLATIONS) \
		checkpoints/ablations/hybrid checkpoints/ablations/hybrid-warm \
		checkpoints/ablations/hybrid-vel checkpoints/ablations/residual-step-adjust \
		--labels "residual (shipped run)" "residual, 0.1-0.3 m/s commands" \
		"scratch (prior=none)" "residual, no plan reward" "residual, hybrid action" \
		"hybrid, warm-started from the joint residual" \
		"hybrid, velocity-weighted, warm from the 300k joint" \
		"joint residual on the step adjustment, warm from the 300k joint" \
		--plan-only --each \
		--out docs/figures/results/learning_curves.png --json docs/results/curves.json
	for d in left:8 right:10 forward:12 backward:12; do \
		MUJOCO_GL=egl $(PY) -m agents.tools.push_trace checkpoints/residual-ppo \
			checkpoints/ablations/hybrid --direction $${d%%:*} --impulse $${d##*:} \
			--out docs/figures/results/push_trace_$${d%%:*}_$${d##*:}.png; \
	done
	for d in left:8 forward:12 backward:14; do \
		MUJOCO_GL=egl $(PY) -m agents.tools.push_trace checkpoints/ablations/residual-step-adjust \
			--direction $${d%%:*} --impulse $${d##*:} \
			--out docs/figures/results/residual-step-adjust/push_trace_$${d%%:*}_$${d##*:}.png; \
	done
	cp docs/results/eval.json checkpoints/residual-ppo/eval.json
	cp docs/results/shipped_dcm4.json checkpoints/residual-ppo-dcm4/eval.json

train: $(STAMP)
	$(PY) train.py

figures: $(STAMP)
	MUJOCO_GL=egl $(PY) -m lipgym.figures --out docs/figures

test: $(STAMP)
	$(VENV)/bin/ruff check .
	MUJOCO_GL=egl $(PY) -m pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	$(PY) benchmarks/bench_lip.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis .ruff_cache
