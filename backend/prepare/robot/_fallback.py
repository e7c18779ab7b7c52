"""A built-in Spot model for machines with neither Menagerie nor its cache.

Same 12 joint and actuator names, joint ranges, body offsets, masses and foot
geoms (``FL FR HL HR``) as Menagerie's ``boston_dynamics_spot/spot.xml``; the
meshes are replaced by boxes and capsules of about the same size.
"""

FALLBACK_MJCF = """
<mujoco model="spot_fallback">
  <compiler angle="radian"/>
  <option integrator="implicitfast" cone="elliptic" impratio="100"/>
  <default>
    <default class="spot">
      <geom solref="0.004 1" rgba="0.9 0.7 0.25 1"/>
      <joint actuatorfrcrange="-1000 1000"/>
      <position kp="500" kv="40" inheritrange="1"/>
      <default class="foot">
        <geom type="sphere" size="0.036" pos="0 0 -0.3365" priority="1" condim="6"
              solimp="0.015 1 0.036" friction="0.8 0.02 0.01" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="body" childclass="spot" pos="0 0 .75">
      <freejoint name="freejoint"/>
      <inertial pos="0.0063944 -9.81216e-05 0.000911379" mass="32.86"
                diaginertia="0.13144 0.13144 0.13144"/>
      <geom type="box" size="0.42 0.095 0.085"/>
      {legs}
    </body>
  </worldbody>
  <contact>
    <exclude body1="body" body2="fl_uleg"/>
    <exclude body1="body" body2="fr_uleg"/>
    <exclude body1="body" body2="hl_uleg"/>
    <exclude body1="body" body2="hr_uleg"/>
  </contact>
  <actuator>{actuators}</actuator>
  <keyframe>
    <key name="home" qpos="0 0 0.46 1 0 0 0 0 1.04 -1.8 0 1.04 -1.8 0 1.04 -1.8 0 1.04 -1.8"
         ctrl="0 1.04 -1.8 0 1.04 -1.8 0 1.04 -1.8 0 1.04 -1.8"/>
  </keyframe>
</mujoco>
"""

_LEG = """
      <body name="{leg}_hip" pos="{x} {y} 0">
        <inertial pos="0 0 0" mass="1.68" diaginertia="0.00226544 0.00211474 0.00181296"/>
        <joint name="{leg}_hx" axis="1 0 0" range="-0.785398 0.785398"/>
        <geom type="cylinder" size="0.05 0.04" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"
              contype="0" conaffinity="0"/>
        <body name="{leg}_uleg" pos="0 {yu} 0">
          <inertial pos="0.00514237 0 -0.121009" mass="2.34"
                    diaginertia="0.0275596 0.0273549 0.00284815"/>
          <joint name="{leg}_hy" axis="0 1 0" range="-0.898845 {hymax}"/>
          <geom type="capsule" size="0.035" fromto="0 0 0 0.025 0 -0.32"/>
          <body name="{leg}_lleg" pos="0.025 0 -0.32">
            <inertial pos="0.00225794 0 -0.180082" mass="0.35"
                      diaginertia="0.00405032 0.00399902 0.00014934"/>
            <joint name="{leg}_kn" axis="0 1 0" range="-2.7929 {knmax}"/>
            <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.30" rgba="0.1 0.1 0.1 1"/>
            <geom name="{foot}" class="foot"/>
          </body>
        </body>
      </body>"""

_LEGS = [
    ("fl", 0.29785, 0.055, 0.1108, 2.29511, -0.254402),
    ("fr", 0.29785, -0.055, -0.1108, 2.24363, -0.255648),
    ("hl", -0.29785, 0.055, 0.1108, 2.29511, -0.247067),
    ("hr", -0.29785, -0.055, -0.1108, 2.29511, -0.248282),
]


def fallback_mjcf() -> str:
    legs = "".join(
        _LEG.format(leg=leg, x=x, y=y, yu=yu, hymax=hy, knmax=kn, foot=leg.upper())
        for leg, x, y, yu, hy, kn in _LEGS
    )
    actuators = "".join(
        f'\n    <position class="spot" name="{leg}_{p}" joint="{leg}_{p}"/>'
        for leg, *_ in _LEGS
        for p in ("hx", "hy", "kn")
    )
    return FALLBACK_MJCF.replace("{legs}", legs).replace("{actuators}", actuators)
