"""An SDFormat model of one sagittal leg (pelvis, thigh, shank, shoe-wearing foot), generated in
code from a participant's anthropometrics, for Drake's MultibodyPlant.

The walker itself uses the closed-form chain of ``leg_geometry.py`` (why: ``docs/plant.md``,
"Inside"). This model is the independent check of that chain, and a starting point for
visualisation. ``tests/systems/plant/test_multibody.py`` compares the two.

Frames: the model's x is forward and z up, and the joints turn about -y. Drake's y points
left, so a positive joint angle turns the distal end forward (counter-clockwise seen from the
left). That is the walker's sign convention: hip flexion, knee extension (``-knee_flexion``)
and ankle dorsiflexion are positive.
"""

from __future__ import annotations

from systems.plant.leg_geometry import BodyGeometry, FootInertia


def leg_sdf(body: BodyGeometry, foot: FootInertia, *, name: str = "leg") -> str:
    """SDFormat 1.9 text: a pelvis welded to the world at the hip joint centre (origin), and
    revolute ``hip`` (thigh angle), ``knee`` (shank minus thigh angle) and ``ankle`` (foot
    relative to shank) joints. The ``foot`` link's frame is the shoe frame's ankle point, with
    the shoe's x forward and z up at zero ankle angle."""
    cx, cz = foot.com_xz_m
    i = foot.inertia_about_ankle_kgm2 - foot.mass_kg * (cx * cx + cz * cz)
    i = max(i, 1e-6)

    def link(link_name: str, length: float, mass: float) -> str:
        return f"""
    <link name="{link_name}">
      <inertial>
        <pose>0 0 {-length / 2} 0 0 0</pose>
        <mass>{mass}</mass>
        <inertia><ixx>{mass * length**2 / 12}</ixx><iyy>{mass * length**2 / 12}</iyy>
          <izz>1e-4</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
    </link>"""

    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{name}">
    <link name="pelvis"/>
    <joint name="pelvis_weld" type="fixed"><parent>world</parent><child>pelvis</child></joint>
    {link("thigh", body.thigh_m, 7.0)}
    <joint name="hip" type="revolute">
      <parent>pelvis</parent><child>thigh</child>
      <axis><xyz>0 -1 0</xyz></axis>
    </joint>
    <joint name="knee" type="revolute">
      <pose relative_to="thigh">0 0 {-body.thigh_m} 0 0 0</pose>
      <parent>thigh</parent><child>shank</child>
      <axis><xyz>0 -1 0</xyz></axis>
    </joint>
    <link name="shank">
      <pose relative_to="knee">0 0 0 0 0 0</pose>
      <inertial>
        <pose>0 0 {-body.shank_m / 2} 0 0 0</pose>
        <mass>3.5</mass>
        <inertia><ixx>0.03</ixx><iyy>0.03</iyy><izz>1e-4</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
    </link>
    <joint name="ankle" type="revolute">
      <pose relative_to="shank">0 0 {-body.shank_m} 0 0 0</pose>
      <parent>shank</parent><child>foot</child>
      <axis><xyz>0 -1 0</xyz></axis>
    </joint>
    <link name="foot">
      <pose relative_to="ankle">0 0 0 0 0 0</pose>
      <inertial>
        <pose>{cx} 0 {cz} 0 0 0</pose>
        <mass>{foot.mass_kg}</mass>
        <inertia><ixx>{i}</ixx><iyy>{i}</iyy><izz>{i}</izz>
          <ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
    </link>
  </model>
</sdf>
"""
