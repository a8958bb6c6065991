<mujoco>
    <mesh file="LINK_1.obj"/>
    <mesh file="LINK_1_collision_0.obj"/>
    <mesh file="LINK_1_collision_1.obj"/>
    <mesh file="LINK_1_collision_2.obj"/>
    <mesh file="LINK_1_collision_3.obj"/>
    <mesh file="LINK_1_collision_4.obj"/>
    <mesh file="LINK_1_collision_5.obj"/>
    <mesh file="LINK_1_collision_6.obj"/>
    <mesh file="LINK_1_collision_7.obj"/>
    <mesh file="LINK_1_collision_8.obj"/>
    <mesh file="LINK_1_collision_9.obj"/>
</mujoco>
