"""SDFormat 1.9 (Gazebo): the scene as one world, one model per link.

Objects are models with one link (no joint: a free body in Gazebo); the table, static parts
and the floor are `<static>` models. Shapes map one to one (capsule and plane included);
collision meshes are the convex hulls MuJoCo collides with, referenced as meshes/*.obj
relative to scene.sdf. Sliding friction goes in each collision's `<surface>` (mu and mu2);
gravity and MuJoCo's timestep go in the world.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from real2sim.export.scene import ExportScene, Link, Shape
from real2sim.export.text import fmt, fmt_vec, plane_half_extents, pose_text, write_meshes, xml_bytes
from real2sim.io.atomic import atomic_write_bytes

SCENE_SDF = "scene.sdf"
SDF_VERSION = "1.9"


def write_sdf(scene: ExportScene, out_dir: Path) -> list[str]:
    """Write scene.sdf and meshes/*.obj into `out_dir` (an existing, empty folder). Returns
    the relative paths written, sorted."""
    meshes = write_meshes(scene, out_dir, capsules_as_meshes=False)
    sdf = ET.Element("sdf", version=SDF_VERSION)
    world = ET.SubElement(sdf, "world", name=scene.name)
    ET.SubElement(world, "gravity").text = fmt_vec(scene.gravity)
    physics = ET.SubElement(world, "physics", name="mujoco_timestep", type="ode")
    ET.SubElement(physics, "max_step_size").text = fmt(scene.timestep)
    ET.SubElement(physics, "real_time_factor").text = "1"
    for link in scene.links:
        world.append(_model_element(link, meshes))
    atomic_write_bytes(out_dir / SCENE_SDF, xml_bytes(sdf))
    return sorted([SCENE_SDF, *meshes.values()])


def _pose(parent: ET.Element, pos, quat) -> None:
    xyz, rpy = pose_text(pos, quat)
    ET.SubElement(parent, "pose").text = f"{xyz} {rpy}"


def _model_element(link: Link, meshes: dict[str, str]) -> ET.Element:
    model = ET.Element("model", name=link.name)
    ET.SubElement(model, "static").text = "true" if link.fixed else "false"
    _pose(model, link.pos, link.quat)
    body = ET.SubElement(model, "link", name=link.name)
    if not link.fixed:
        inertial = ET.SubElement(body, "inertial")
        _pose(inertial, link.com, link.inertia_quat)  # principal axes: a diagonal tensor
        ET.SubElement(inertial, "mass").text = fmt(link.mass)
        inertia = ET.SubElement(inertial, "inertia")
        for key, value in zip(("ixx", "iyy", "izz"), link.principal_inertia):
            ET.SubElement(inertia, key).text = fmt(value)
        for key in ("ixy", "ixz", "iyz"):
            ET.SubElement(inertia, key).text = "0"
    for shape in link.colliders:
        collision = _shape_element(body, "collision", shape, meshes)
        ode = ET.SubElement(ET.SubElement(ET.SubElement(collision, "surface"), "friction"), "ode")
        ET.SubElement(ode, "mu").text = fmt(shape.friction)
        ET.SubElement(ode, "mu2").text = fmt(shape.friction)
    for shape in link.visuals:
        visual = _shape_element(body, "visual", shape, meshes)
        material = ET.SubElement(visual, "material")
        ET.SubElement(material, "ambient").text = fmt_vec(shape.rgba)
        ET.SubElement(material, "diffuse").text = fmt_vec(shape.rgba)
    return model


def _shape_element(parent: ET.Element, tag: str, shape: Shape, meshes: dict[str, str]) -> ET.Element:
    element = ET.SubElement(parent, tag, name=shape.name)
    _pose(element, shape.pos, shape.quat)
    geometry = ET.SubElement(element, "geometry")
    size = shape.size
    if shape.kind == "mesh":
        ET.SubElement(ET.SubElement(geometry, "mesh"), "uri").text = meshes[shape.name]
    elif shape.kind == "box":
        ET.SubElement(ET.SubElement(geometry, "box"), "size").text = fmt_vec(2.0 * size)
    elif shape.kind == "sphere":
        ET.SubElement(ET.SubElement(geometry, "sphere"), "radius").text = fmt(size[0])
    elif shape.kind in ("cylinder", "capsule"):  # SDF's capsule length: the cylinder part
        element_kind = ET.SubElement(geometry, shape.kind)
        ET.SubElement(element_kind, "radius").text = fmt(size[0])
        ET.SubElement(element_kind, "length").text = fmt(2.0 * size[1])
    elif shape.kind == "plane":
        plane = ET.SubElement(geometry, "plane")
        ET.SubElement(plane, "normal").text = "0 0 1"  # in the shape's frame, posed above
        ET.SubElement(plane, "size").text = fmt_vec([2.0 * h for h in plane_half_extents(shape)])
    else:  # scene.read_scene admits only the kinds above
        raise AssertionError(f"unhandled shape kind {shape.kind}")
    return element
