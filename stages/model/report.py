"""Section renderer for the ``model`` stage: the robot, its masses and limits, the racket."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from swingopt.reports.sections import Section
from swingopt.reports.sections.generic import esc, html_table

if TYPE_CHECKING:
    from swingopt.pipeline.artefacts import Artefact



def render_model(art: Artefact) -> Section:
    """Robot summary, racket mass properties and the joint-limit table."""
    s = art.first("/model/summary")
    r = s["racket"]
    spec = r["spec"]
    inertia = r["inertia_kgm2"]
    overview = html_table(
        ["quantity", "value"],
        [
            ["robot", s["robot"]],
            ["credit", s.get("credit", "")],
            ["degrees of freedom", f"{len(s['dof_names'])} (6 root + {len(s['joint_names'])} joints)"],
            ["total mass (robot + racket)", f"{s['total_mass_kg']:.3f} kg"],
            ["racket mass / length", f"{r['mass_kg']:.3f} kg / {spec['length']:.3f} m"],
            ["racket balance point (from butt)", f"{r['balance_from_butt_m']:.3f} m"],
            ["racket inertia about COM (xx, yy, zz)", ", ".join(f"{inertia[i][i]:.3e}" for i in range(3)) + " kg m²"],
            ["sweet spot (racket frame)", ", ".join(f"{v:.3f}" for v in r["sweet_spot_m"]) + " m"],
            ["grip: xyz / rpy", f"{r['grip_xyz_m']} m / {r['grip_rpy_deg']} deg"],
        ],
    )
    rows = [
        [n, f"{math.degrees(lo):.2f}", f"{math.degrees(hi):.2f}", f"{v:.1f}", f"{e:.1f}"]
        for n, lo, hi, v, e in zip(s["joint_names"], s["lower_rad"], s["upper_rad"], s["velocity_rad_s"], s["effort_nm"])
    ]
    limits = html_table(["joint", "lower [deg]", "upper [deg]", "|velocity| [rad/s]", "peak torque [N m]"], rows)
    body = (
        f"<h3>Robot and racket</h3>{overview}"
        f"<details><summary>Joint limits ({len(rows)} joints)</summary>{limits}</details>"
        f"<p class='note'>Frames: hand <code>{esc(s['frames']['hand'])}</code>, sweet spot "
        f"<code>{esc(s['frames']['sweet_spot'])}</code> (its z axis is the face normal n).</p>"
    )
    return Section(stage="model", title="Robot model (URDF + racket)", html=body)
