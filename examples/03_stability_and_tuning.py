"""
Stability and tuning: paper gains against LQR gains
===================================================

The paper's gains were tuned by experiment. Here they are judged by the spectral radius
of the exact Jacobian of the sampled closed loop (controller's Newton root by the
implicit function theorem, plant's RK4 step by AD) at the 3^4 = 81 constant poses that
cover the task's workspace, against gains designed by ``tune`` (a discrete LQR realised
through the servo-constraint controller). A radius above 1 is a pose where the
linearised loop grows.
"""

# %%
# The grid and the paper's gains
# ------------------------------
import numpy as np
from matplotlib.figure import Figure

from servoctc.analysis.stability import analyze, pose_grid
from servoctc.analysis.tuning import grid_spectral_radii, tune
from servoctc.cases.acroboter_planar import paper_scenario

scenario = paper_scenario()
poses = pose_grid(scenario, levels=3)  # rows of p: four outputs vary, three levels each
print(poses.shape, "poses of", [o.name for o in scenario.model.outputs])
paper = grid_spectral_radii(scenario, levels=3)
print(f"paper gains: radius {paper.min():.5f} - {paper.max():.5f}, {np.sum(paper > 1)} poses > 1")

# %%
# LQR gains
# ---------
# One LQR design (at the final pose, input weight 1e-3), full matrices, judged on the
# same 81 poses. ``servoctc tune`` tries a few designs and keeps the best.
design = tune(scenario, design_poses=("final",), r_values=(1e-3,))
KP, KD = design.gains.KP, design.gains.KD
lqr = grid_spectral_radii(scenario, KP, KD, levels=3)
print(f"LQR gains:   radius {lqr.min():.5f} - {lqr.max():.5f}, {np.sum(lqr > 1)} poses > 1")

# %%
# The radius at every pose, the poses ordered by the paper gains' radius.
order = np.argsort(paper)
fig = Figure(figsize=(8, 4), layout="constrained")
ax = fig.add_subplot()
ax.plot(paper[order], "o-", ms=3, label="paper gains (diagonal)")
ax.plot(lqr[order], "s-", ms=3, label="LQR gains (full)")
ax.axhline(1.0, color="k", lw=0.8)
ax.axhline(0.995, color="k", lw=0.8, ls=":", label="target 0.995")
ax.set_xlabel("pose of the 81-pose grid (ordered by the paper gains' radius)")
ax.set_ylabel("spectral radius of the one-step map")
ax.legend()

# %%
# Where in the workspace: the swinging unit's horizontal position and height, each dot
# the largest radius of the 9 poses there (the grid's other two outputs vary).
names = [o.name for o in scenario.model.outputs]
ix, iz = names.index("x_SU"), names.index("z_SU")
spots = np.unique(poses[:, [ix, iz]], axis=0)


def worst(radii):
    at = [np.all(poses[:, [ix, iz]] == s, axis=1) for s in spots]
    return np.array([radii[a].max() for a in at])


fig_workspace = Figure(figsize=(8, 4), layout="constrained")
axs = fig_workspace.subplots(1, 2, sharey=True)
for a, radii, title in zip(axs, (paper, lqr), ("paper gains", "LQR gains"), strict=True):
    dots = a.scatter(*spots.T, c=worst(radii), s=200, cmap="coolwarm", vmin=0.985, vmax=1.015)
    a.set_title(title)
    a.set_xlabel("x_SU, m")
    a.margins(0.2)
axs[0].set_ylabel("z_SU, m")
fig_workspace.colorbar(dots, ax=axs, label="largest spectral radius")

# %%
# Modes at the final pose
# -----------------------
# The eigenvalues of the one-step map; the least damped are the connector's swing
# (the task's zero dynamics), which the diagonal gains cannot reach.
final_paper = analyze(scenario, "final")
final_lqr = analyze(scenario, "final", KP=KP, KD=KD)
print("final pose: paper", round(final_paper.spectral_radius, 6), "LQR", end=" ")
print(round(final_lqr.spectral_radius, 6))
fig_eigenvalues = final_lqr.plot()

# %%
# The closed loop over 10 s
# -------------------------
# Past the paper's 6 s the difference shows: with the paper's gains the final pose
# (radius > 1) slowly diverges, the LQR gains converge.
long_paper = scenario.replace(t_final=10.0).run()
long_lqr = scenario.replace(t_final=10.0, KP=KP, KD=KD).run()
late = long_paper.t > 8.0
errors = {}
for label, res in (("paper", long_paper), ("LQR", long_lqr)):
    errors[label] = float(np.max(np.abs(res.phis[late])))
    print(f"{label}: largest servo-constraint error on (8, 10] s: {errors[label]:.2e}")
fig_long = Figure(figsize=(8, 3.5), layout="constrained")
ax = fig_long.add_subplot()
for label, res in (("paper", long_paper), ("LQR", long_lqr)):
    ax.semilogy(res.t, np.max(np.abs(res.phis), axis=1) + 1e-12, label=label)
ax.set_xlabel("t, s")
ax.set_ylabel("max |g(q) - p(t)|")
ax.legend()
