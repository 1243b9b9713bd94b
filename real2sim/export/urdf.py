"""URDF (PyBullet, Isaac Sim's importer, Drake, ROS): the scene as one file and one file per link.

scene.urdf: a root link `world`; the fixed links (table, static parts, floor) hang on `fixed`
joints, every object on a `floating` joint whose origin is the object's pose (six degrees of
freedom: a free body). Loaders that do not simulate floating joints (PyBullet turns them into
fixed ones) should load the per-link files instead: <link>.urdf is the link alone in its own
frame, to be placed at the pose that export.json records (the README shows the loop).

What URDF cannot say: no capsule (written as its convex hull, CAPSULE_SEGMENTS around), no
plane (the floor becomes a thin box under the plane), no friction in the standard (PyBullet's
`<contact><lateral_friction>` extension carries the sliding friction; others ignore it).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from real2sim.export.scene import ExportScene, Link, Shape, rotation_from_quat
from real2sim.export.text import (fmt, fmt_vec, plane_half_extents, pose_text, write_meshes,
                                  xml_bytes)
from real2sim.io.atomic import atomic_write_bytes

SCENE_URDF = "scene.urdf"
ROOT_LINK = "world"
FLOOR_THICKNESS_M = 0.1  # the box standing in for a plane, its top on the plane
_NOTE = (" Exported by real2sim from a MuJoCo scene. Each object is a free body: a 'floating' "
         "joint from 'world' at the object's pose. Simulators without floating joints "
         "(PyBullet makes them fixed) should load <link>.urdf per link at the pose in "
         "export.json. Fixed links: the table, static parts and the floor. ")


def write_urdf(scene: ExportScene, out_dir: Path) -> list[str]:
    """Write scene.urdf, <link>.urdf for every link and meshes/*.obj into `out_dir` (an
    existing, empty folder). Returns the relative paths written, sorted."""
    meshes = write_meshes(scene, out_dir, capsules_as_meshes=True)
    robot = ET.Element("robot", name=scene.name)
    robot.append(ET.Comment(_NOTE))
    ET.SubElement(robot, "link", name=ROOT_LINK)
    for link in scene.links:
        robot.append(link_element(link, meshes))
        joint = ET.SubElement(robot, "joint", name=f"{link.name}_{'fixed' if link.fixed else 'free'}",
                              type="fixed" if link.fixed else "floating")
        xyz, rpy = pose_text(link.pos, link.quat)
        ET.SubElement(joint, "origin", xyz=xyz, rpy=rpy)
        ET.SubElement(joint, "parent", link=ROOT_LINK)
        ET.SubElement(joint, "child", link=link.name)
    written = [SCENE_URDF]
    atomic_write_bytes(out_dir / SCENE_URDF, xml_bytes(robot))
    for link in scene.links:
        single = ET.Element("robot", name=link.name)
        single.append(link_element(link, meshes))
        atomic_write_bytes(out_dir / f"{link.name}.urdf", xml_bytes(single))
        written.append(f"{link.name}.urdf")
    return sorted(written + list(meshes.values()))


def link_element(link: Link, meshes: dict[str, str]) -> ET.Element:
    """<link> with its inertial (free links only), visuals and collisions, in the link frame."""
    element = ET.Element("link", name=link.name)
    if not link.fixed:
        inertial = ET.SubElement(element, "inertial")
        xyz, rpy = pose_text(link.com, link.inertia_quat)
        ET.SubElement(inertial, "origin", xyz=xyz, rpy=rpy)
        ET.SubElement(inertial, "mass", value=fmt(link.mass))
        ixx, iyy, izz = link.principal_inertia
        # Principal axes are the origin's rotation, so the tensor is diagonal there.
        ET.SubElement(inertial, "inertia", ixx=fmt(ixx), ixy="0", ixz="0", iyy=fmt(iyy),
                      iyz="0", izz=fmt(izz))
    for shape in link.visuals:
        visual = _shape_element(element, "visual", shape, meshes)
        material = ET.SubElement(visual, "material", name=shape.name)
        ET.SubElement(material, "color", rgba=fmt_vec(shape.rgba))
    for shape in link.colliders:
        _shape_element(element, "collision", shape, meshes)
    if link.colliders:
        contact = ET.SubElement(element, "contact")
        ET.SubElement(contact, "lateral_friction", value=fmt(link.colliders[0].friction))
    return element


def _shape_element(parent: ET.Element, tag: str, shape: Shape, meshes: dict[str, str]) -> ET.Element:
    element = ET.SubElement(parent, tag, name=shape.name)
    pos = shape.pos
    if shape.kind == "plane":  # a box whose top face is the plane
        pos = shape.pos - rotation_from_quat(shape.quat)[:, 2] * (FLOOR_THICKNESS_M / 2.0)
    xyz, rpy = pose_text(pos, shape.quat)
    ET.SubElement(element, "origin", xyz=xyz, rpy=rpy)
    geometry = ET.SubElement(element, "geometry")
    size = shape.size
    if shape.name in meshes:
        ET.SubElement(geometry, "mesh", filename=meshes[shape.name])
    elif shape.kind == "box":
        ET.SubElement(geometry, "box", size=fmt_vec(2.0 * size))
    elif shape.kind == "sphere":
        ET.SubElement(geometry, "sphere", radius=fmt(size[0]))
    elif shape.kind == "cylinder":
        ET.SubElement(geometry, "cylinder", radius=fmt(size[0]), length=fmt(2.0 * size[1]))
    elif shape.kind == "plane":
        half_x, half_y = plane_half_extents(shape)
        ET.SubElement(geometry, "box", size=fmt_vec([2 * half_x, 2 * half_y, FLOOR_THICKNESS_M]))
    else:  # scene.read_scene admits only the kinds above
        raise AssertionError(f"unhandled shape kind {shape.kind}")
    return element
