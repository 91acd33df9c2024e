"""
Deployment: the controller step in C
====================================

``servoctc codegen`` writes the paper controller's step (eq. 8, backward Euler, Newton's
method with the exact Jacobian) as C99 that needs only libm: no Python, no CasADi, no
allocation. Here a small C program of our own calls it every step, fed with the
measurements of a Python run, and its inputs are compared with the ones Python applied.

::

    Python run (VM)  --q_i, qdot_i, p(t_i + h)-->  replay.c  --u_i-->  compare
                                                   sv_ctrl_step()
"""

# %%
# Generate the C
# --------------
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from servoctc.cases.acroboter_planar import paper_scenario

out = Path("out/examples/05_deployment")
c_dir = out / "c"
if c_dir.exists():
    shutil.rmtree(c_dir)
gen = subprocess.run(
    [sys.executable, "-m", "servoctc", "codegen", "--out", str(c_dir)],
    capture_output=True,
    text=True,
)
assert gen.returncode == 0, gen.stderr
print(gen.stdout)
print(sorted(p.name for p in c_dir.iterdir()))

# %%
# The generated test program repeats one step recorded in Python:
test = subprocess.run(["make", "-s", "-C", str(c_dir), "test"], capture_output=True, text=True)
print(test.stdout)

# %%
# A small C program of our own
# ----------------------------
# It reads the initial ``z = [qd, yd, u, lambda]`` and then, one line per step, the
# measured ``q, qdot`` and the task ``p(t_i + h)``; it prints the inputs ``u`` that
# ``sv_ctrl_step`` computes. The desired state ``qd, yd`` is the controller's own: the
# first ``2 n`` entries of ``z`` after each step.
replay_c = r"""
#include <stdio.h>
#include <string.h>
#include "servoctc_params.h"

int main(int argc, char **argv) {
  FILE *in = fopen(argv[1], "r");
  if (!in) return 3;
  sv_ctrl_params P;
  sv_default_params(&P);  /* the paper's gains, h = 0.01 s, Newton tol 1e-10 */
  double z[SV_NZ], q[SV_N], qdot[SV_N], p[SV_L], qd[SV_N], yd[SV_N];
  for (int k = 0; k < SV_NZ; ++k) if (fscanf(in, "%lf", &z[k]) != 1) return 4;
  for (;;) {
    int ok = 1;
    for (int k = 0; k < SV_N && ok; ++k) ok = fscanf(in, "%lf", &q[k]) == 1;
    for (int k = 0; k < SV_N && ok; ++k) ok = fscanf(in, "%lf", &qdot[k]) == 1;
    for (int k = 0; k < SV_L && ok; ++k) ok = fscanf(in, "%lf", &p[k]) == 1;
    if (!ok) break;
    memcpy(qd, z, sizeof qd);
    memcpy(yd, z + SV_N, sizeof yd);
    sv_step_info info;
    int status = sv_ctrl_step(&P, qd, yd, q, qdot, p, z, &info);
    if (status != SV_OK) { fprintf(stderr, "status %d\n", status); return 2; }
    for (int k = 0; k < SV_L; ++k) printf("%.17g ", z[2 * SV_N + k]);
    printf("%d\n", info.iterations);
  }
  return 0;
}
"""
(c_dir / "replay.c").write_text(replay_c)
sources = sorted(str(p) for p in c_dir.glob("*.c") if p.name != "test_controller.c")
exe = c_dir / "replay"
cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
build = [cc, "-O2", "-std=c99", "-Wall", "-o", str(exe), *sources, "-lm"]
subprocess.run(build, check=True, capture_output=True)

# %%
# Replay a Python run
# -------------------
# The paper scenario on the CasADi VM for 6 s; row ``i`` of the result holds the
# measurement at ``t_i`` and the input held on ``[t_i, t_i + h]``.
scenario = paper_scenario().replace(backend="vm")
result = scenario.run()
controller = scenario.controller()
start = controller.initial_state(scenario.qd0, scenario.yd0)
z0 = np.concatenate([start.qd, start.yd, start.u, start.lam])
steps = len(result.t) - 1
p_next = np.array([scenario.reference((i + 1) * scenario.h) for i in range(steps)])
lines = [" ".join(f"{v:.17g}" for v in z0)]
for i in range(steps):
    row = np.concatenate([result.q[i], result.qdot[i], p_next[i]])
    lines.append(" ".join(f"{v:.17g}" for v in row))
(out / "replay_input.txt").write_text("\n".join(lines) + "\n")
replay = subprocess.run([str(exe), str(out / "replay_input.txt")], capture_output=True, text=True)
assert replay.returncode == 0, replay.stderr
table = np.loadtxt(replay.stdout.splitlines(), ndmin=2)
u_c, iterations_c = table[:, :-1], table[:, -1].astype(int)
u_py = result.u[:steps]
difference = np.max(np.abs(u_c - u_py), axis=1)
print(f"{steps} steps in C: max |u_C - u_Python| = {difference.max():.2e} N", end=", ")
same_iterations = bool(np.array_equal(iterations_c, result.newton_iters[:steps]))
print(f"Newton iterations {iterations_c.sum()}, the same at every step: {same_iterations}")

# %%
# The inputs Python applied and the difference of C's, step by step.
fig = Figure(figsize=(9, 5), layout="constrained")
ax_u, ax_d = fig.subplots(2, 1, sharex=True)
t = result.t[:steps]
for k, name in enumerate(result.inputs):
    ax_u.plot(t, u_py[:, k], label=f"{name} (Python)")
    ax_u.plot(t[::25], u_c[::25, k], "k.", ms=3)
ax_u.set_ylabel("u, N")
ax_u.legend(ncol=5, fontsize="small")
ax_d.semilogy(t, difference + 1e-18)
ax_d.set_ylabel("max |u_C - u_Python|, N")
ax_d.set_xlabel("t, s")
