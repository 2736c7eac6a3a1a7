"""The model's state equations (course eq. 8-9), written out for the model in hand."""
from __future__ import annotations

import math


def _short(name):
    return name.replace("/jointset/", "").replace("/forceset/", "")


def _crossed(sk, muscle):
    """The coordinates whose joints the muscle's path crosses (joints above some of its bodies but
    not all of them), in the skeleton's order."""
    chains = [set(sk._chain[b][0]) if b != "ground" else set() for b in muscle.path.bodies()]
    crossed = set().union(*chains) - set.intersection(*chains) if chains else set()
    return [c.name for i, c in enumerate(sk.coordinates) if i in crossed]


def describe(model, latex: bool = False) -> str:
    sk = model.skeleton
    k = 1 if latex else 0
    lines = []
    states = [_short(n) for n in model.states.names]
    inputs = [_short(n) for n in model.inputs.names]
    if latex:
        lines.append(r"\begin{aligned}")
        lines.append(r"x &= [%s]^T \\" % ", ".join(r"\mathrm{%s}" % s.replace("_", r"\_") for s in states))
        lines.append(r"u &= [%s]^T \\" % ", ".join(r"\mathrm{%s}" % s.replace("_", r"\_") for s in inputs))
    else:
        lines.append(f"Model {model.name} ({model.source}): x' = f(t, x, u, p)")
        lines.append(f"  states  x = [{', '.join(states)}]")
        lines.append(f"  inputs  u = [{', '.join(inputs)}]")
        lines.append("")
    c = sk.coordinates[0].name
    for m in model.muscles:
        pts = " -> ".join(f"{p.body}({', '.join(f'{v:g}' for v in p.location[:2])})" for p in m.path.points)
        act = m.activation.equation(m.name)[k] if m.activation.states else None
        mt = m.formulation.equation(m.name)[k]
        if latex:
            lines.append(r"&\text{%s: } l_{MT}(q) = \textstyle\sum |P_{i+1}(q) - P_i(q)|,\ r(q) = -\partial l_{MT}/\partial q \\"
                         % m.name)
            if act:
                lines.append(act + r" \\")
            lines.append(mt + r" \\")
        else:
            lines.append(f"Muscle {m.name}: F_M0 = {m.max_isometric_force:g} N, l_M_opt = {m.optimal_fiber_length:g} m, "
                         f"l_T_slack = {m.tendon_slack_length:g} m, v_M_max = {m.max_contraction_velocity:g} l_M_opt/s, "
                         f"alpha_0 = {math.degrees(m.pennation_angle_at_optimal):g} deg; curves {m.curves.name}")
            cs = _crossed(sk, m) or [c]
            q = ", ".join(cs)
            v = " + ".join(f"(dl_MT/d{x}) {x}'" for x in cs)
            r = ", ".join(f"r_{x} = -dl_MT/d{x}" for x in cs) if len(cs) > 1 else f"r({q}) = -dl_MT/d{q}"
            lines.append(f"  path  l_MT({q}) = sum |P_i+1 - P_i| over {pts};  v_MT = {v};  {r};  "
                         f"M = r F" + (" (each coordinate)" if len(cs) > 1 else ""))
            if act:
                lines.append("  " + act)
            lines.append("  " + mt)
            lines.append("")
    for f in model.passive_forces:
        lines.append((f.equation()[k] + r" \\") if latex else f"Passive {f.name} on {f.coordinate}: {f.equation()[0]}")
    if latex:
        lines.append(r"\dot\theta &= \omega \\")
        lines.append(sk.equation()[1])
        lines.append(r"\end{aligned}")
    else:
        lines.append("")
        lines.append("Skeleton: " + ",  ".join(f"d{cc.name}/dt = {cc.name}'" for cc in sk.coordinates))
        lines.append("  " + sk.equation()[0])
    return "\n".join(lines)
