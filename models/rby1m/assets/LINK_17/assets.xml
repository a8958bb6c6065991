<mujoco>
    <mesh file="LINK_17_0.obj"/>
    <mesh file="LINK_17_1.obj"/>
    <mesh file="LINK_17_collision_0.obj"/>
    <mesh file="LINK_17_collision_1.obj"/>
    <mesh file="LINK_17_collision_2.obj"/>
    <mesh file="LINK_17_collision_3.obj"/>
</mujoco>
