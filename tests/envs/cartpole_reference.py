#!/usr/bin/env python3
"""Independent CartPole-v1 reference, and a check of `env_replay` against it.

The reference is a direct transcription of Gymnasium's CartPoleEnv.step
(gymnasium/envs/classic_control/cartpole.py) plus its TimeLimit wrapper, in plain Python
floats: Python's float arithmetic, `**` and `math.cos/sin` are what Gymnasium's step runs.
It shares no code with the C++ env.

  cartpole_reference.py --env-replay build/experiments/env_replay --cases 300 --seed 1

runs env_replay on random start states and action sequences and checks every printed step
against the reference: state values within --tol (default 1e-12) and every reward,
terminated and truncated flag equal. Exit 0 when all agree, 1 otherwise.
"""
import argparse
import math
import random
import subprocess
import sys

GRAVITY = 9.8
MASSCART = 1.0
MASSPOLE = 0.1
TOTAL_MASS = MASSPOLE + MASSCART
LENGTH = 0.5
POLEMASS_LENGTH = MASSPOLE * LENGTH
FORCE_MAG = 10.0
TAU = 0.02
THETA_THRESHOLD = 12 * 2 * math.pi / 360
X_THRESHOLD = 2.4


def step(state, action):
    x, x_dot, theta, theta_dot = state
    force = FORCE_MAG if action == 1 else -FORCE_MAG
    costheta = math.cos(theta)
    sintheta = math.sin(theta)
    temp = (force + POLEMASS_LENGTH * theta_dot**2 * sintheta) / TOTAL_MASS
    thetaacc = (GRAVITY * sintheta - costheta * temp) / (
        LENGTH * (4.0 / 3.0 - MASSPOLE * costheta**2 / TOTAL_MASS))
    xacc = temp - POLEMASS_LENGTH * thetaacc * costheta / TOTAL_MASS
    x = x + TAU * x_dot
    x_dot = x_dot + TAU * xacc
    theta = theta + TAU * theta_dot
    theta_dot = theta_dot + TAU * thetaacc
    new_state = (x, x_dot, theta, theta_dot)
    terminated = bool(x < -X_THRESHOLD or x > X_THRESHOLD
                      or theta < -THETA_THRESHOLD or theta > THETA_THRESHOLD)
    return new_state, 1.0, terminated


def trajectory(state, actions, limit):
    """Rows (step, x, x_dot, theta, theta_dot, reward, terminated, truncated) until the episode ends."""
    rows = []
    for i, a in enumerate(actions, start=1):
        state, reward, terminated = step(state, a)
        truncated = i >= limit
        rows.append((i, *state, reward, int(terminated), int(truncated)))
        if terminated or truncated:
            break
    return rows


def random_case(rng, limit):
    kind = rng.random()
    if kind < 0.6:    # Gymnasium's start distribution, widened a little
        state = [rng.uniform(-0.1, 0.1) for _ in range(4)]
    elif kind < 0.9:  # anywhere inside the non-terminal region
        state = [rng.uniform(-2.4, 2.4), rng.uniform(-3, 3),
                 rng.uniform(-THETA_THRESHOLD, THETA_THRESHOLD), rng.uniform(-3, 3)]
    else:             # right at the termination thresholds
        state = [rng.choice([-1, 1]) * X_THRESHOLD, 0.0,
                 rng.choice([-1, 1]) * THETA_THRESHOLD, 0.0]
    n = rng.choice([1, 5, 50, limit + 10])
    if rng.random() < 0.3:
        # A balancing policy, so that some sequences run into the time limit.
        actions, s = [], tuple(state)
        for _ in range(n):
            a = 1 if (s[2] + 0.5 * s[3] + 0.01 * s[0] + 0.1 * s[1]) > 0 else 0
            actions.append(a)
            s, _, _ = step(s, a)
    else:
        actions = [rng.randrange(2) for _ in range(n)]
    return state, actions


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-replay", required=True, help="path of the env_replay executable")
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tol", type=float, default=1e-12)
    ap.add_argument("--env", default="cartpole", choices=["cartpole", "cartpole-v0"])
    args = ap.parse_args()
    limit = 500 if args.env == "cartpole" else 200
    rng = random.Random(args.seed)
    worst, steps, failures, truncations, terminations = 0.0, 0, 0, 0, 0
    for case in range(args.cases):
        state, actions = random_case(rng, limit)
        expected = trajectory(tuple(state), actions, limit)
        cmd = [args.env_replay, "--env", args.env,
               "--state", ",".join(repr(v) for v in state),
               "--actions", ",".join(str(a) for a in actions)]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            print(f"case {case}: env_replay exited {out.returncode}: {out.stderr.strip()}")
            failures += 1
            continue
        lines = out.stdout.strip().split("\n")
        if lines[0] != "step,x,x_dot,theta,theta_dot,reward,terminated,truncated":
            print(f"case {case}: unexpected header {lines[0]!r}")
            failures += 1
            continue
        got = [line.split(",") for line in lines[1:]]
        if len(got) != len(expected):
            print(f"case {case}: {len(got)} steps printed, reference has {len(expected)}")
            failures += 1
            continue
        for g, e in zip(got, expected):
            diff = max(abs(float(g[j]) - e[j]) for j in range(1, 5))
            worst = max(worst, diff)
            flags_ok = int(g[0]) == e[0] and float(g[5]) == e[5] and int(g[6]) == e[6] and int(g[7]) == e[7]
            if diff > args.tol or not flags_ok:
                print(f"case {case} step {e[0]}: got {g}, expected {e} (max diff {diff:.3g})")
                failures += 1
                break
        steps += len(expected)
        terminations += expected[-1][6] if expected else 0
        truncations += expected[-1][7] if expected else 0
    print(f"cases {args.cases}, steps {steps}, episodes ending terminated {terminations}, "
          f"truncated {truncations}, max |diff| {worst:.3g}, failures {failures}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
