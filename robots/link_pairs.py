"""Which link pairs of a robot can meet: the self-collision pairs PyBullet checks in validation and the
offline stage's discovery pool (``offline.collision_scope=all``) both come from :func:`candidate_pairs`."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from swingopt.robots.loader import SwingModel


def _link(joint: ET.Element, tag: str) -> str:
    """The ``link`` attribute of a URDF joint's ``parent`` or ``child`` element."""
    element = joint.find(tag)
    if element is None or element.get("link") is None:
        raise ValueError(f"URDF joint {joint.get('name')!r} has no {tag} link")
    return str(element.get("link"))


def urdf_parents(urdf: str) -> tuple[dict[str, str], ET.Element]:
    """Each URDF link's parent link (child name -> parent name), and the parsed document."""
    root = ET.fromstring(urdf)
    return {_link(j, "child"): _link(j, "parent") for j in root.findall("joint")}, root


def candidate_pairs(sm: SwingModel) -> list[tuple[str, str]]:
    """Self-collision pairs worth checking: links that are not neighbours and can actually meet.

    A pair is a candidate when both links have collision boxes, they are at least three
    joints apart in the kinematic tree, and one of them is a distal arm link (the links
    after the fourth joint of an arm group, and the racket) or they are the knees, shins
    and feet of opposite legs. The rest (e.g. thigh against pelvis) can only touch
    through the joint limits, and filtering them keeps the step fast.
    """
    parent, root = urdf_parents(sm.urdf)
    shaped = {str(e.get("name")) for e in root.findall("link") if e.find("collision") is not None}
    child_of_joint = {str(j.get("name")): _link(j, "child") for j in root.findall("joint")}
    g = sm.desc.groups

    def chain(link: str) -> list[str]:
        out = [link]
        while link in parent:
            link = parent[link]
            out.append(link)
        return out

    def distance(a: str, b: str) -> int:
        ca, cb = chain(a), chain(b)
        common = next(x for x in ca if x in cb)
        return ca.index(common) + cb.index(common)

    def below(group: str, joint: int) -> set[str]:
        first = child_of_joint[g[group][joint]]
        return {first} | {x for x in parent if first in chain(x)}

    distal = below("right_arm", 3) | below("left_arm", 3)
    legs = {side: below(side, 2) for side in ("left_leg", "right_leg")}
    names = sorted(shaped)
    pairs = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if distance(a, b) < 3:
                continue
            knees = (a in legs["left_leg"] and b in legs["right_leg"]) or (b in legs["left_leg"] and a in legs["right_leg"])
            if a in distal or b in distal or knees:
                pairs.append((a, b))
    return pairs
