"""Contact forces from a photoelastic experiment, analysed with softshear's
estimators (forcestat) from Python.

A photoelastic force inversion gives, per contact, the normal and tangential
force (newtons), the contact angle (degrees) and the branch vector between
the two disk centres (millimetres). This script reads such a CSV and
measures what the paper measures: P(f_n), P(f̃_t), the fabric and force
anisotropies (Fourier and tensor methods, with the τ/p check), the per-angle
fits of P(f_n | α) and the Fourier form of b(α), the joint fit of P(f_n, α)
with its α-integral and the Bessel form.

    python examples/python/photoelastic.py my_contacts.csv --area 1.2e5
    python examples/python/photoelastic.py            # a demonstration file

The CSV needs columns f_n, f_t and alpha (radians) or alpha_deg (degrees),
optionally l_x, l_y (the branch vector; with --area they give the stress);
any of , ; or tab as delimiter, # comments. Units cancel: forces are
normalised by their mean. Without a file, the script writes one in those
units (forces with 5 % inversion noise, angles rounded to 1°) from a small
simulated packing sheared to γ = 0.01, and analyses it.
"""

import argparse
import math
import os

import numpy as np

import softshear


def demonstration_csv(path: str) -> float:
    """Writes a photoelastic-style CSV from a simulated state; returns the
    image area in mm²."""
    run = softshear.run(
        {"packing": {"n": 2000, "seed": 11}, "shear": {"gamma_max": 0.01}},
        os.path.join(os.path.dirname(path), "photoelastic_run"),
        progress=False,
        analyse=False,
    )
    state = run[-1]
    c = state.contacts
    newtons, mm = 2.5, 4.0  # force unit k_n r̄ and length unit r̄ in the lab
    rng = np.random.default_rng(2026)
    noise = 1 + 0.05 * rng.standard_normal(len(c))
    # The angle of the normal from i's side, in [0°, 360°) like an image
    # analysis reports it; the branch vector points from j to i.
    deg = np.round(np.degrees(np.arctan2(c.branch[:, 1], c.branch[:, 0])) % 360.0)
    with open(path, "w") as f:
        f.write("# photoelastic force inversion, frame 1 (demonstration data)\n")
        f.write("f_n;f_t;alpha_deg;l_x;l_y\n")
        for k in range(len(c)):
            f.write(
                f"{c.f_n[k] * newtons * noise[k]:.5g};{c.f_t[k] * newtons * noise[k]:.5g};{deg[k]:.0f};"
                f"{c.branch[k, 0] * mm:.4f};{c.branch[k, 1] * mm:.4f}\n"
            )
    return state.area * mm * mm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("csv", nargs="?", help="contact CSV (default: write a demonstration file)")
    parser.add_argument("--area", type=float, help="area of the imaged region (units of l²), for the stress")
    parser.add_argument("--out", default=os.path.join("out", "photoelastic"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    path, area = args.csv, args.area
    if path is None:
        path = os.path.join(args.out, "contacts.csv")
        area = demonstration_csv(path)
        print(f"wrote the demonstration file {path}")

    data = softshear.read_contacts_csv(path)
    f_n, f_t, alpha = data["f_n"], data["f_t"], data["alpha"]
    print(f"{len(f_n)} contacts from {path}")
    fn, ft = softshear.normalise(f_n, f_t, alpha)

    p_fn = softshear.histogram(fn, bins=25, range=(0.0, 5.0))
    p_ft = softshear.histogram(ft, bins=25, range=(0.0, 5.0))
    print(f"P(f_n): {p_fn.total - p_fn.above} of {p_fn.total} contacts below 5⟨f_n⟩; P(f̃_t) likewise {p_ft.total - p_ft.above}")

    fourier = softshear.fourier_anisotropies(f_n, f_t, alpha)
    for name, h in [("a", fourier.fabric), ("a_n", fourier.normal), ("a_t", fourier.tangential)]:
        print(f"{name:>4} = {h.amplitude:.4f} at {math.degrees(h.phase):6.1f}°")
    if data["branch"] is not None and area is not None:
        t = softshear.tensor_anisotropies(f_n, f_t, alpha, data["branch"], area=area)
        print(
            f"tensor method: a = {t.tensor.a:.4f}, a_n = {t.tensor.a_n:.4f}, a_t = {t.tensor.a_t:.4f}; "
            f"τ/p = {t.check.tau_over_p:.4f} against (a + a_n + a_t)/2 = {t.check.first_order:.4f}"
        )
        # Orientations from the major principal stress axis (the
        # compression direction), as the paper bins them.
        origin = t.tensor.theta_sigma
    else:
        origin = fourier.normal.phase
    rel = softshear.fold_angles(alpha - origin)
    offset = float(softshear.fold_angles([-math.pi / 24])[0])  # 12 bins centred on α′ = 0

    bins = softshear.fit_angular_bins(fn, rel, 12, offset)
    print(" α′/°      n     ν      b      w      δ")
    for b in bins:
        if b.fit is None:
            print(f"{math.degrees(b.alpha_center):5.0f} {b.n:6d}  ({b.failure})")
        else:
            p = b.fit.params
            print(f"{math.degrees(b.alpha_center):5.0f} {b.n:6d} {p.nu:6.3f} {p.b:6.3f} {p.w:6.3f} {p.delta:6.3f}")
    b_alpha = softshear.fit_bin_parameter(bins, "b")
    print(f"b(α′) = {b_alpha.mean:.3f} [1 + {b_alpha.harmonic.amplitude:.3f} cos 2(α′ − {math.degrees(b_alpha.harmonic.phase):.1f}°)]")

    joint = softshear.fit_joint(fn, rel, offset=offset)
    p, e = joint.params, joint.errors
    print(
        f"joint fit: ν = {p.nu:.3f} ± {e.nu:.3f}, b = {p.b:.3f} ± {e.b:.3f}, w = {p.w:.3f} ± {e.w:.3f}, "
        f"δ = {p.delta:.3f} ± {e.delta:.3f}, a_b = {p.a_b:.3f} ± {e.a_b:.3f}; KS p = {joint.goodness.ks_p_value:.3g}"
    )
    integrated = softshear.joint_marginal_f(p, joint.norm, p_fn.centers)
    bessel = softshear.bessel_curves(p, p_fn.centers)
    print(f"Eq. 7 drops exp(−C cos² 2α) with C = {bessel.dropped_coefficient:.3f}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure")
        return
    fig, ax = plt.subplots(figsize=(5, 3.5))
    shown = p_fn.density > 0
    ax.errorbar(p_fn.centers[shown], p_fn.density[shown], yerr=p_fn.sigma[shown], fmt="o", ms=3, label="data")
    ax.plot(p_fn.centers, integrated, label="joint fit, ∫ dα")
    ax.plot(p_fn.centers, bessel.paper, "--", label="Bessel form (Eq. 7)")
    ax.set_yscale("log")
    ax.set_xlabel("f_n")
    ax.set_ylabel("P(f_n)")
    ax.legend()
    fig.tight_layout()
    figure = os.path.join(args.out, "p_fn.png")
    fig.savefig(figure, dpi=120)
    print(f"figure: {figure}")


if __name__ == "__main__":
    main()
