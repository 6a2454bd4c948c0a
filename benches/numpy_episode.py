#!/usr/bin/env python3
"""A straightforward numpy version of the same sampled-data loop the Rust core runs:
fuzzy PD (paper scheduler, dW = 1 - 0.5 mu_Z(e/E)), computed torque with the physical
preset's lumped model, RK4 plant with zero-order hold, 1 kHz, 5 s, Table 4's step.

Prints JSON: seconds per episode (best of N) and the per-joint IAE, so the Rust bench can
report the speed ratio and a test can compare the numbers (an independent implementation).
Usage: numpy_episode.py [--reps N] [--params j0,mu,m_lift,m_rad,c3,g] [--gains 12 comma values]
"""
import argparse
import json
import math
import time

import numpy as np


def run(params, gains, dt=1e-3, T=5.0):
    j0, mu, m_lift, m_rad, c3, g = params
    kpb, kpr, kdb, kdr = (np.array(gains[3 * k:3 * k + 3]) for k in range(4))
    E = np.array([math.radians(20.0), 0.4, 0.5])
    q = np.array([math.radians(30.0), 0.1, 0.5])
    v = np.zeros(3)
    qd = np.array([math.radians(10.0), 0.5, 1.0])

    def mu_z(x):
        return np.maximum(0.0, 1.0 - np.abs(x))

    def forward(q, v, tau):
        r = q[2] + c3
        D = np.array([j0 + mu * r * r, m_lift, m_rad])
        Cq = np.array([2 * mu * r * v[2] * v[0], 0.0, -mu * r * v[0] ** 2])
        G = np.array([0.0, m_lift * g, 0.0])
        return (tau - Cq - G) / D

    n = int(round(T / dt))
    iae = np.zeros(3)
    last = np.abs(q - qd)
    for k in range(n):
        e = q - qd
        dw = 1.0 - 0.5 * mu_z(e / E)
        kp = kpb + kpr * dw
        kd = kdb + kdr * dw
        a = -kp * e - kd * v
        r = q[2] + c3
        D = np.array([j0 + mu * r * r, m_lift, m_rad])
        Cq = np.array([2 * mu * r * v[2] * v[0], 0.0, -mu * r * v[0] ** 2])
        G = np.array([0.0, m_lift * g, 0.0])
        tau = D * a + Cq + G
        # RK4, force held over the period
        a1 = forward(q, v, tau)
        q2, v2 = q + 0.5 * dt * v, v + 0.5 * dt * a1
        a2 = forward(q2, v2, tau)
        q3, v3 = q + 0.5 * dt * v2, v + 0.5 * dt * a2
        a3 = forward(q3, v3, tau)
        q4, v4 = q + dt * v3, v + dt * a3
        a4 = forward(q4, v4, tau)
        q = q + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        now = np.abs(q - qd)
        iae += 0.5 * dt * (now + last)
        last = now
    return iae, q


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--params", default="0.1,2.0,5.0,2.0,-0.2,9.81")
    ap.add_argument("--gains", default="50,27.92,35.69,50,27.79,35.03,10.99,10.61,12,14,10,12")
    a = ap.parse_args()
    params = [float(x) for x in a.params.split(",")]
    gains = [float(x) for x in a.gains.split(",")]
    best = math.inf
    for _ in range(a.reps):
        t0 = time.perf_counter()
        iae, q = run(params, gains)
        best = min(best, time.perf_counter() - t0)
    print(json.dumps({"seconds_per_episode": best, "iae": iae.tolist(), "final_q": q.tolist(),
                      "numpy": np.__version__}))


if __name__ == "__main__":
    main()
