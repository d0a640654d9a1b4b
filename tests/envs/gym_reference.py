#!/usr/bin/env python3
"""Independent references of Gymnasium's classic-control envs, and a check of `env_replay`.

Each reference is a direct transcription of Gymnasium's step (gymnasium/envs/classic_control/
{cartpole,acrobot,mountain_car,pendulum}.py) plus its TimeLimit wrapper, in plain Python floats:
Python's float arithmetic, `**` and `math.cos/sin` are what Gymnasium's step runs on numpy
float64 scalars. It shares no code with the C++ envs.

  gym_reference.py --env-replay build/experiments/env_replay --env cartpole --cases 300 --seed 1

runs env_replay on random start states and action sequences and checks every printed step
against the reference, within --tol (default 1e-12) per state value, with every reward,
terminated and truncated flag equal. CartPole and MountainCar are compared along whole
trajectories; Acrobot and Pendulum are chaotic, so each of their steps is checked as a single
step from the state env_replay printed before it (the spread of whole trajectories is
reported too). Exit 0 when all agree, 1 otherwise.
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


# --- CartPole ---------------------------------------------------------------------------------


def cartpole_step(state, action):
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



# --- Acrobot-v1 ("book" dynamics) ---------------------------------------------------------
def acrobot_dsdt(s_augmented):
    m1, m2, l1, lc1, lc2, I1, I2, g = 1.0, 1.0, 1.0, 0.5, 0.5, 1.0, 1.0, 9.8
    a = s_augmented[-1]
    theta1, theta2, dtheta1, dtheta2 = s_augmented[:-1]
    d1 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * math.cos(theta2)) + I1 + I2
    d2 = m2 * (lc2**2 + l1 * lc2 * math.cos(theta2)) + I2
    phi2 = m2 * lc2 * g * math.cos(theta1 + theta2 - math.pi / 2.0)
    phi1 = (-m2 * l1 * lc2 * dtheta2**2 * math.sin(theta2)
            - 2 * m2 * l1 * lc2 * dtheta2 * dtheta1 * math.sin(theta2)
            + (m1 * lc1 + m2 * l1) * g * math.cos(theta1 - math.pi / 2) + phi2)
    ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * dtheta1**2 * math.sin(theta2) - phi2) / (
        m2 * lc2**2 + I2 - d2**2 / d1)
    ddtheta1 = -(d2 * ddtheta2 + phi1) / d1
    return [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]


def wrap(x, m, M):
    diff = M - m
    while x > M:
        x = x - diff
    while x < m:
        x = x + diff
    return x


def bound(x, m, M):
    return min(max(x, m), M)


def acrobot_step(state, action):
    y0 = list(state) + [[-1.0, 0.0, +1][action]]
    dt = 0.2 - 0
    dt2 = dt / 2.0
    k1 = acrobot_dsdt(y0)
    k2 = acrobot_dsdt([y + dt2 * k for y, k in zip(y0, k1)])
    k3 = acrobot_dsdt([y + dt2 * k for y, k in zip(y0, k2)])
    k4 = acrobot_dsdt([y + dt * k for y, k in zip(y0, k3)])
    ns = [y0[i] + dt / 6.0 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]) for i in range(4)]
    ns[0] = wrap(ns[0], -math.pi, math.pi)
    ns[1] = wrap(ns[1], -math.pi, math.pi)
    ns[2] = bound(ns[2], -4 * math.pi, 4 * math.pi)
    ns[3] = bound(ns[3], -9 * math.pi, 9 * math.pi)
    terminated = bool(-math.cos(ns[0]) - math.cos(ns[1] + ns[0]) > 1.0)
    return tuple(ns), (-1.0 if not terminated else 0.0), terminated


# --- MountainCar-v0 ---------------------------------------------------------------------------
def mountaincar_step(state, action):
    position, velocity = state
    velocity += (action - 1) * 0.001 + math.cos(3 * position) * (-0.0025)
    velocity = min(max(velocity, -0.07), 0.07)
    position += velocity
    position = min(max(position, -1.2), 0.6)
    if position == -1.2 and velocity < 0:
        velocity = 0
    terminated = bool(position >= 0.5 and velocity >= 0)
    return (position, velocity), -1.0, terminated


# --- Pendulum-v1 ------------------------------------------------------------------------------
def angle_normalize(x):
    return ((x + math.pi) % (2 * math.pi)) - math.pi


def pendulum_step(state, u):
    th, thdot = state
    g, m, l, dt = 10.0, 1.0, 1.0, 0.05
    u = min(max(u, -2.0), 2.0)
    costs = angle_normalize(th) ** 2 + 0.1 * thdot**2 + 0.001 * (u**2)
    newthdot = thdot + (3 * g / (2 * l) * math.sin(th) + 3.0 / (m * l**2) * u) * dt
    newthdot = min(max(newthdot, -8.0), 8.0)
    newth = th + newthdot * dt
    return (newth, newthdot), -costs, False


# --- Random cases -----------------------------------------------------------------------------
def cartpole_case(rng, limit):
    kind = rng.random()
    if kind < 0.6:    # Gymnasium's start distribution, widened a little
        state = [rng.uniform(-0.1, 0.1) for _ in range(4)]
    elif kind < 0.9:  # anywhere inside the non-terminal region
        state = [rng.uniform(-2.4, 2.4), rng.uniform(-3, 3),
                 rng.uniform(-THETA_THRESHOLD, THETA_THRESHOLD), rng.uniform(-3, 3)]
    else:             # right at the termination thresholds
        state = [rng.choice([-1, 1]) * X_THRESHOLD, 0.0, rng.choice([-1, 1]) * THETA_THRESHOLD, 0.0]
    n = rng.choice([1, 5, 50, limit + 10])
    if rng.random() < 0.3:
        # A balancing policy, so that some sequences run into the time limit.
        actions, s = [], tuple(state)
        for _ in range(n):
            a = 1 if (s[2] + 0.5 * s[3] + 0.01 * s[0] + 0.1 * s[1]) > 0 else 0
            actions.append(a)
            s, _, _ = cartpole_step(s, a)
    else:
        actions = [rng.randrange(2) for _ in range(n)]
    return state, actions


def acrobot_case(rng, limit):
    if rng.random() < 0.5:
        state = [rng.uniform(-0.1, 0.1) for _ in range(4)]
    else:  # anywhere, including velocities beyond the clip limits and angles to wrap
        state = [rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi),
                 rng.uniform(-15, 15), rng.uniform(-30, 30)]
    n = rng.choice([1, 10, 100, limit + 10])
    if rng.random() < 0.3:  # pump energy: torque along the first link's velocity
        actions, s = [], tuple(state)
        for _ in range(n):
            a = 2 if s[2] > 0 else 0
            actions.append(a)
            s, _, _ = acrobot_step(s, a)
    else:
        actions = [rng.randrange(3) for _ in range(n)]
    return state, actions


def mountaincar_case(rng, limit):
    state = [rng.uniform(-1.2, 0.6), rng.uniform(-0.07, 0.07)] if rng.random() < 0.5 else [rng.uniform(-0.6, -0.4), 0.0]
    n = rng.choice([1, 20, limit + 10])
    if rng.random() < 0.4:  # push along the velocity: reaches the goal
        actions, s = [], tuple(state)
        for _ in range(n):
            a = 2 if s[1] >= 0 else 0
            actions.append(a)
            s, _, _ = mountaincar_step(s, a)
    elif rng.random() < 0.5:  # drive into the left wall
        actions = [0] * n
    else:
        actions = [rng.randrange(3) for _ in range(n)]
    return state, actions


def pendulum_case(rng, limit):
    state = [rng.uniform(-math.pi, math.pi), rng.uniform(-1, 1)] if rng.random() < 0.5 else \
        [rng.uniform(-10, 10), rng.uniform(-9, 9)]
    n = rng.choice([1, 20, limit + 10])
    actions = [rng.uniform(-3, 3) for _ in range(n)]  # beyond +-2 too: the env clips
    return state, actions


ENVS = {
    # name: (step, limit, header, random case, compare whole trajectories)
    "cartpole": (cartpole_step, 500, "x,x_dot,theta,theta_dot", cartpole_case, True),
    "cartpole-v0": (cartpole_step, 200, "x,x_dot,theta,theta_dot", cartpole_case, True),
    "acrobot": (acrobot_step, 500, "theta1,theta2,dtheta1,dtheta2", acrobot_case, False),
    "mountaincar": (mountaincar_step, 200, "position,velocity", mountaincar_case, True),
    "pendulum": (pendulum_step, 200, "theta,theta_dot", pendulum_case, False),
}


def trajectory(step, state, actions, limit):
    """Rows (step, *state, reward, terminated, truncated) until the episode ends."""
    rows = []
    for i, a in enumerate(actions, start=1):
        state, reward, terminated = step(state, a)
        truncated = i >= limit
        rows.append((i, *state, reward, int(terminated), int(truncated)))
        if terminated or truncated:
            break
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env-replay", required=True, help="path of the env_replay executable")
    ap.add_argument("--env", default="cartpole", choices=sorted(ENVS))
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tol", type=float, default=1e-12)
    args = ap.parse_args()
    step, limit, header, make_case, whole = ENVS[args.env]
    d = len(header.split(","))
    rng = random.Random(args.seed)
    worst, spread, steps, failures, ends = 0.0, 0.0, 0, 0, {"terminated": 0, "truncated": 0}
    for case in range(args.cases):
        state, actions = make_case(rng, limit)
        cmd = [args.env_replay, "--env", args.env, "--state", ",".join(repr(v) for v in state),
               "--actions", ",".join(repr(a) for a in actions)]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            print(f"case {case}: env_replay exited {out.returncode}: {out.stderr.strip()}")
            failures += 1
            continue
        lines = out.stdout.strip().split("\n")
        if lines[0] != f"step,{header},reward,terminated,truncated":
            print(f"case {case}: unexpected header {lines[0]!r}")
            failures += 1
            continue
        got = [[float(v) for v in line.split(",")] for line in lines[1:]]
        free = trajectory(step, tuple(state), actions, limit)
        if len(got) != len(free) and whole:
            print(f"case {case}: {len(got)} steps printed, reference has {len(free)}")
            failures += 1
            continue
        prev = tuple(state)
        for i, g in enumerate(got):
            if whole:
                e = free[i]
            else:
                # One step from the state env_replay printed before (exact: 17 digits round-trip).
                ns, r, term = step(prev, actions[i])
                e = (i + 1, *ns, r, int(term), int(i + 1 >= limit))
                if i < len(free):
                    spread = max(spread, max(abs(g[j] - free[i][j]) for j in range(1, d + 1)))
            diff = max(abs(g[j] - e[j]) for j in range(1, d + 1))
            worst = max(worst, diff, abs(g[d + 1] - e[d + 1]))
            flags_ok = int(g[0]) == e[0] and int(g[d + 2]) == e[d + 2] and int(g[d + 3]) == e[d + 3]
            if diff > args.tol or abs(g[d + 1] - e[d + 1]) > args.tol or not flags_ok:
                print(f"case {case} step {i + 1}: got {g}, expected {e} (max diff {diff:.3g})")
                failures += 1
                break
            prev = tuple(g[1:d + 1])
        else:
            last = got[-1] if got else None
            if last and int(last[d + 2]) == 0 and int(last[d + 3]) == 0 and len(got) < len(actions):
                print(f"case {case}: env_replay stopped after {len(got)} steps without an episode end")
                failures += 1
        steps += len(got)
        if got:
            ends["terminated"] += int(got[-1][d + 2])
            ends["truncated"] += int(got[-1][d + 3])
    extra = "" if whole else f", whole-trajectory spread {spread:.3g} (chaotic, informational)"
    print(f"{args.env}: cases {args.cases}, steps {steps}, episodes ending terminated {ends['terminated']}, "
          f"truncated {ends['truncated']}, max |diff| {worst:.3g}{extra}, failures {failures}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
