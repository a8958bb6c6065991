<mujoco>
    <mesh file="LINK_5.obj"/>
    <mesh file="LINK_5_collision_0.obj"/>
    <mesh file="LINK_5_collision_1.obj"/>
    <mesh file="LINK_5_collision_2.obj"/>
    <mesh file="LINK_5_collision_3.obj"/>
    <mesh file="LINK_5_collision_4.obj"/>
    <mesh file="LINK_5_collision_5.obj"/>
    <mesh file="LINK_5_collision_6.obj"/>
    <mesh file="LINK_5_collision_7.obj"/>
    <mesh file="LINK_5_collision_8.obj"/>
    <mesh file="LINK_5_collision_9.obj"/>
    <mesh file="LINK_5_collision_10.obj"/>
    <mesh file="LINK_5_collision_11.obj"/>
    <mesh file="LINK_5_collision_12.obj"/>
    <mesh file="LINK_5_collision_13.obj"/>
    <mesh file="LINK_5_collision_14.obj"/>
    <mesh file="LINK_5_collision_15.obj"/>
    <mesh file="LINK_5_collision_16.obj"/>
    <mesh file="LINK_5_collision_17.obj"/>
    <mesh file="LINK_5_collision_18.obj"/>
    <mesh file="LINK_5_collision_19.obj"/>
    <mesh file="LINK_5_collision_20.obj"/>
    <mesh file="LINK_5_collision_21.obj"/>
    <mesh file="LINK_5_collision_22.obj"/>
    <mesh file="LINK_5_collision_23.obj"/>
</mujoco>
