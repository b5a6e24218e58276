"""softshear from Python: run a 2 000-disk protocol, then plot τ/p(γ) and
P(f_n | α) in three directions from the stored states.

    pip install ./python matplotlib tqdm      # once, from the repository root
    python examples/python/quickstart.py      # about 20 s on two cores

Writes the run into out/quickstart/ and, beside its states, stress_ratio.png
and conditional.png (--analyse adds the analysis and report `softshear run`
writes). Ctrl-C
stops the run after the state being computed; running the script again
resumes it.
"""

import argparse
import math
import os

import numpy as np

import softshear


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--disks", type=int, default=2000)
    parser.add_argument("--out", default=os.path.join("out", "quickstart"))
    parser.add_argument("--threads", type=int, default=0)
    parser.add_argument(
        "--analyse", action="store_true", help="also write the full analysis and report (minutes for 61 states)"
    )
    args = parser.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = softshear.run({"packing": {"n": args.disks}}, args.out, threads=args.threads, analyse=args.analyse)
    log = run.shear_log_arrays()
    print(f"{len(run)} states in {run.path}")

    # τ/p(γ) with the tanh fit of the jammed states.
    jammed = np.logical_and.accumulate(log["jammed"])
    gamma, ratio = log["gamma"][jammed], log["stress_ratio"][jammed]
    fit = softshear.fit_tanh(gamma, ratio)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(gamma, ratio, "o", ms=3, label="states")
    if fit.undetermined is None:
        g = np.linspace(0, gamma.max(), 200)
        ax.plot(g, fit.m * np.tanh(g / fit.gamma0), label=f"{fit.m:.3f} tanh(γ/{fit.gamma0:.4f})")
    ax.set_xlabel("γ")
    ax.set_ylabel("τ/p")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "stress_ratio.png"), dpi=120)
    print(f"τ/p = m tanh(γ/γ₀): m = {fit.m:.4f} ± {fit.m_err:.4f}, γ₀ = {fit.gamma0:.5f} ± {fit.gamma0_err:.5f}")

    # P(f_n | α′) at the largest strain, α′ from the compression axis, in
    # the bins centred on 0° (compression), 45° and 90° (extension).
    state = run[-1]
    f, alpha, _ = state.joint_input()
    defaults = softshear.analysis_defaults()
    bins = defaults["angular_bins"]
    h = softshear.joint_histogram(f, alpha, force_bins=25, range=(0.0, 5.0), angular_bins=bins, offset=defaults["angular_offset"])
    per_bin = softshear.fit_angular_bins(f, alpha, bins, defaults["angular_offset"])
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for degrees in (0, 45, 90):
        k = int(round(math.radians(degrees) / (math.pi / bins))) % bins
        p, s = h.conditional[k], h.conditional_sigma[k]
        shown = p > 0
        label = f"α′ = {degrees}°"
        if per_bin[k].fit is not None:
            label += f" (b = {per_bin[k].fit.params.b:.2f})"
        ax.errorbar(h.f_centers[shown], p[shown], yerr=s[shown], fmt="o-", ms=3, label=label)
    ax.set_yscale("log")
    ax.set_xlabel("f_n = F_n/⟨F_n⟩")
    ax.set_ylabel("P(f_n | α′)")
    ax.set_title(f"γ = {state.gamma:.4f}, {len(state.contacts)} contacts")
    ax.legend()
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "conditional.png"), dpi=120)
    joint = softshear.fit_joint(f, alpha, clusters=state.joint_input()[2], offset=defaults["angular_offset"])
    print(f"joint fit at γ = {state.gamma:.4f}: a_b = {joint.params.a_b:.4f} ± {joint.errors.a_b:.4f}")
    print(f"figures: {os.path.join(args.out, 'stress_ratio.png')}, {os.path.join(args.out, 'conditional.png')}")


if __name__ == "__main__":
    main()
