<mujoco>
    <mesh file="LINK_3_0.obj"/>
    <mesh file="LINK_3_1.obj"/>
    <mesh file="LINK_3_collision_0.obj"/>
    <mesh file="LINK_3_collision_1.obj"/>
    <mesh file="LINK_3_collision_2.obj"/>
    <mesh file="LINK_3_collision_3.obj"/>
    <mesh file="LINK_3_collision_4.obj"/>
    <mesh file="LINK_3_collision_5.obj"/>
    <mesh file="LINK_3_collision_6.obj"/>
    <mesh file="LINK_3_collision_7.obj"/>
    <mesh file="LINK_3_collision_8.obj"/>
    <mesh file="LINK_3_collision_9.obj"/>
    <mesh file="LINK_3_collision_10.obj"/>
    <mesh file="LINK_3_collision_11.obj"/>
</mujoco>
