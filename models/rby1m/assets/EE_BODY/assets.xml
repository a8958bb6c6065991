<mujoco>
    <mesh file="EE_BODY.obj"/>
    <mesh file="EE_BODY_hull.obj"/>
</mujoco>
