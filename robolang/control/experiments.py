"""Re-runnable experiments behind docs/control.md: feedforward comparison and gain sweep.

``python -m robolang.control.experiments`` runs the thesis program (programs/thesis.rob) through a real
embedded compute-server process, once with velocity feedforward only and once with torque
feedforward, on each plant, and prints the Markdown table of docs/control.md.
``--sweep`` prints the tracking error against the servo bandwidth (how the gains were
chosen). Everything is deterministic: the same numbers on every run.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

#: The thesis program (programs/thesis.rob) as Controller calls: (method, target, time).
THESIS = (
    ("ipretraj",),
    ("jvia", (928.58, 0.00, 1122.93, 5.97, -78.21), 2.0),
    ("jpos", (794.20, 4.76, 718.94, 5.97, -78.21), 3.0),
    ("cvia", (879.46, -165.49, 1381.27, 5.11, -77.89), 1.0),
    ("cpos", (594.14, 554.94, 1160.23, 5.20, -77.73), 4.0),
    ("qpretraj",),
)
#: The last target of the thesis program, mm.
THESIS_END = np.array(THESIS[4][1][:3])



def thesis_robot():
    """The IRB-6 model the experiments run the thesis program on: ``load("irb6")``.

    Its check admits the program unchanged (docs/irb6.md, "Joint limits"); tests/control asserts it.
    """
    from ..robot import load
    return load("irb6")


def run_thesis(controller, settle: float = 0.5) -> dict:
    """Drive ``controller`` through :data:`THESIS`, hold ``settle`` s; return the report."""
    for call in THESIS:
        getattr(controller, call[0])(*call[1:])
    if settle > 0:
        controller.wait(settle)
    return controller.report()


def end_error_mm(controller) -> float:
    """Distance of the actual tool position from the thesis program's last target, mm."""
    return float(np.linalg.norm(np.array(controller.here()[:3]) - THESIS_END))


def compare_feedforward(plants=("payload", "masses", "payload+masses", "exact"), *,
                        server=None, robot=None, gains=None) -> list[dict]:
    """Thesis program with velocity feedforward only vs torque feedforward, per plant.

    Returns rows ``{"plant", "torque_ff", "max_tool_mm", "rms_tool_mm", "max_joint_deg",
    "end_mm"}``.
    """
    from .controller import Controller
    robot = robot or thesis_robot()
    rows = []
    for plant in plants:
        for ff in (False, True):
            c = Controller(robot, server=server, torque_ff=ff, plant=plant, gains=gains)
            try:
                rep = run_thesis(c)["program"]
                rows.append({"plant": plant, "torque_ff": ff,
                             "max_tool_mm": rep["max_tool_error_mm"],
                             "rms_tool_mm": rep["rms_tool_error_mm"],
                             "max_joint_deg": max(rep["max_error_deg"]),
                             "peak_torque": rep["peak_torque_Nm"],
                             "end_mm": end_error_mm(c)})
            finally:
                c.close()
    return rows


def feedforward_table(rows) -> str:
    """Markdown table of :func:`compare_feedforward` rows with the peak-error ratio."""
    out = ["| plant | feedforward | peak tool error (mm) | RMS tool error (mm) | "
           "peak joint error (°) | error at rest, last target (mm) | peak ratio vel/torque |",
           "|---|---|---|---|---|---|---|"]
    by = {(r["plant"], r["torque_ff"]): r for r in rows}
    for r in rows:
        ratio = ""
        if r["torque_ff"] and (r["plant"], False) in by:
            ratio = f"{by[(r['plant'], False)]['max_tool_mm'] / r['max_tool_mm']:.1f}×"
        out.append(f"| {r['plant']} | {'velocity + torque' if r['torque_ff'] else 'velocity only'}"
                   f" | {r['max_tool_mm']:.3f} | {r['rms_tool_mm']:.3f} | "
                   f"{r['max_joint_deg']:.4f} | {r['end_mm']:.3f} | {ratio} |")
    return "\n".join(out)


def bandwidth_sweep(bandwidths=(5.0, 8.0, 10.0, 15.0, 20.0), *, plant="payload",
                    server=None) -> list[dict]:
    """Thesis program with torque feedforward for several arm bandwidths (Hz).

    The wrist joints get ``4/3`` of the arm bandwidth (capped by the 1 kHz rule).
    """
    from .controller import Controller
    from .servo import tune_gains
    robot = thesis_robot()
    rows = []
    for f in bandwidths:
        fw = min(f * 4.0 / 3.0, 0.15 / (2 * np.pi * 0.001))
        gains = tune_gains(robot, bandwidth_hz=(f, f, f, fw, fw))
        out = {"bandwidth_hz": f}
        for ff in (False, True):
            c = Controller(robot, server=server, torque_ff=ff, plant=plant, gains=gains)
            try:
                rep = run_thesis(c)["program"]
                key = "torque" if ff else "velocity"
                out[f"{key}_max_tool_mm"] = rep["max_tool_error_mm"]
                out[f"{key}_end_mm"] = end_error_mm(c)
                out[f"{key}_saturated"] = sum(rep["saturated_samples"])
            finally:
                c.close()
        rows.append(out)
    return rows


def sweep_table(rows) -> str:
    out = ["| arm bandwidth (Hz) | peak tool error, velocity ff (mm) | peak tool error, torque ff "
           "(mm) | ratio | at rest, torque ff (mm) | saturated samples |",
           "|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['bandwidth_hz']:g} | {r['velocity_max_tool_mm']:.3f} | "
                   f"{r['torque_max_tool_mm']:.3f} | "
                   f"{r['velocity_max_tool_mm'] / r['torque_max_tool_mm']:.1f}× | "
                   f"{r['torque_end_mm']:.3f} | {r['torque_saturated']} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m robolang.control.experiments",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--plant", action="append", help="plant(s) to compare (default: all)")
    ap.add_argument("--server", help="HOST:PORT of a running compute server "
                                     "(default: an embedded server process)")
    ap.add_argument("--sweep", action="store_true", help="also print the bandwidth sweep")
    args = ap.parse_args(argv)
    plants = tuple(args.plant) if args.plant else ("payload", "masses", "payload+masses",
                                                   "exact")
    print(feedforward_table(compare_feedforward(plants, server=args.server)))
    if args.sweep:
        print()
        print(sweep_table(bandwidth_sweep(server=args.server)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
