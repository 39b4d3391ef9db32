<!-- The four-wheel traction cart on a flat floor: floor, light and cameras (Menagerie style). -->
<mujoco model="traction_cart4 scene">
  <include file="cart4.xml"/>

  <statistic center="0 0 0.1" extent="1"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="-90" elevation="-15" offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512"
             height="3072"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.2 0.3 0.4"
             rgb2="0.1 0.2 0.3" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="1 1"
              reflectance="0.2"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 5" dir="0 0.3 -1" directional="true"/>
    <!-- friction 0 0 0: the wheels have priority, so their friction is the contact's -->
    <geom name="floor" type="plane" size="0 0 0.05" material="groundplane" friction="0 0 0"/>
    <camera name="overview" mode="targetbody" target="chassis" pos="0 -6 2"/>
  </worldbody>

  <!-- The wheels touch the floor through these pairs only (the wheel geoms have contype 0):
       a pair has solreffriction, the friction rows' own reference (as scene.xml; issue 24,
       docs/mujoco.md). build_cart4 sets them per mode: the native settings, or condim 1
       with the pre-issue-24 normal for injected friction. -->
  <contact>
    <pair name="contact_fl_floor" geom1="contact_fl" geom2="floor" condim="3"
          friction="0.10193679918450561 0.10193679918450561 0 0 0" solref="0.005 1"
          solreffriction="0.3 1" solimp="0.03 0.03 0.001 0.5 2"/>
    <pair name="contact_fr_floor" geom1="contact_fr" geom2="floor" condim="3"
          friction="0.10193679918450561 0.10193679918450561 0 0 0" solref="0.005 1"
          solreffriction="0.3 1" solimp="0.03 0.03 0.001 0.5 2"/>
    <pair name="contact_rl_floor" geom1="contact_rl" geom2="floor" condim="3"
          friction="0.10193679918450561 0.10193679918450561 0 0 0" solref="0.005 1"
          solreffriction="0.3 1" solimp="0.03 0.03 0.001 0.5 2"/>
    <pair name="contact_rr_floor" geom1="contact_rr" geom2="floor" condim="3"
          friction="0.10193679918450561 0.10193679918450561 0 0 0" solref="0.005 1"
          solreffriction="0.3 1" solimp="0.03 0.03 0.001 0.5 2"/>
  </contact>
</mujoco>
