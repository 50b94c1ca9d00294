"""Small scenario texts the tier-2 tests share: a 0.6 × 0.4 × 0.8 m box of 20 kg on a floor F1
against a wall F2 (normal +y), pushed by actuator-line robots."""

from __future__ import annotations


def box_against_wall(name: str, floor_mu: float, pushers: int, faces: list[str],
                     description: str) -> str:
    prims = ", ".join(f'"{f}"' for f in faces)
    return f"""
name = "{name}"
description = "{description}"

[object]
box = [0.6, 0.4, 0.8]
mass = 20.0

[[environment.solid]]
name = "floor"
faces = [{{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = {floor_mu} }}]

[[environment.solid]]
name = "wall"
faces = [{{ label = "F2", normal = [0, 1, 0], point = [0, 0, 0], mu = 0.0 }}]

[[robots]]
name = "pusher"
role = "active"
model = "actuator-line"
count = {pushers}
primitives = [{prims}]
max_per_primitive = 1
mu = 0.5
"""
