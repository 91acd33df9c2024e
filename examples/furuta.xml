<!-- A Furuta (rotary inverted) pendulum: an arm turning about the vertical axis, a
     pendulum hinged at its tip about the arm's own axis (example 10 and
     tests/test_mjcf_spatial.py). Contacts are off: servoctc has none. -->
<mujoco model="furuta">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="RK4">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <body name="arm" pos="0 0 0.3">
      <joint name="base" type="hinge" axis="0 0 1" damping="0.01"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0.2"/>
      <body name="pendulum" pos="0.2 0 0">
        <joint name="swing" type="hinge" axis="1 0 0" damping="0.002"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.008" mass="0.08"/>
        <site name="tip" pos="0 0 -0.3"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="tau" joint="base" gear="1" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
