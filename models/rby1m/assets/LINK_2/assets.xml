<mujoco>
    <mesh file="LINK_2_0.obj"/>
    <mesh file="LINK_2_1.obj"/>
    <mesh file="LINK_2_collision_0.obj"/>
    <mesh file="LINK_2_collision_1.obj"/>
    <mesh file="LINK_2_collision_2.obj"/>
    <mesh file="LINK_2_collision_3.obj"/>
    <mesh file="LINK_2_collision_4.obj"/>
    <mesh file="LINK_2_collision_5.obj"/>
    <mesh file="LINK_2_collision_6.obj"/>
    <mesh file="LINK_2_collision_7.obj"/>
    <mesh file="LINK_2_collision_8.obj"/>
    <mesh file="LINK_2_collision_9.obj"/>
    <mesh file="LINK_2_collision_10.obj"/>
    <mesh file="LINK_2_collision_11.obj"/>
    <mesh file="LINK_2_collision_12.obj"/>
    <mesh file="LINK_2_collision_13.obj"/>
    <mesh file="LINK_2_collision_14.obj"/>
    <mesh file="LINK_2_collision_15.obj"/>
    <mesh file="LINK_2_collision_16.obj"/>
</mujoco>
