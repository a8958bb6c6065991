<mujoco model="rby1m_v1.2">
  <compiler angle="radian" autolimits="true" eulerseq="xyz" />

  <default>
    <joint armature="10" damping="50" range="-3.14 3.14" />
    <material specular="0.5" shininess="0.25" />
  </default>

  <visual>
    <map force="0.1" zfar="30" />
    <rgba haze="0.15 0.25 0.35 1" />
    <quality shadowsize="4096" />
    <global offwidth="800" offheight="800" />
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.3 0.5 0.7" rgb2="0 0 0" width="512" height="512" />
    <texture name="plane" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".1 0.15 0.2" width="512" height="512"
      mark="cross" markrgb=".8 .8 .8" />
    <material name="plane" reflectance="0.3" texture="plane" texrepeat="1 1" texuniform="true" />

    <include file="./assets/materials.xml" />
    <include file="./assets/base/assets.xml" />
    <include file="./assets/EE_BODY/assets.xml" />
    <include file="./assets/EE_FINGER/assets.xml" />
    <include file="./assets/LINK_1/assets.xml" />
    <include file="./assets/LINK_2/assets.xml" />
    <include file="./assets/LINK_3/assets.xml" />
    <include file="./assets/LINK_4/assets.xml" />
    <include file="./assets/LINK_5/assets.xml" />
    <include file="./assets/LINK_6/assets.xml" />
    <include file="./assets/LINK_7/assets.xml" />
    <include file="./assets/LINK_8/assets.xml" />
    <include file="./assets/LINK_9/assets.xml" />
    <include file="./assets/LINK_10/assets.xml" />
    <include file="./assets/LINK_11/assets.xml" />
    <include file="./assets/LINK_12_V1.1/assets.xml" />
    <include file="./assets/LINK_13_V1.1/assets.xml" />
    <include file="./assets/LINK_14/assets.xml" />
    <include file="./assets/LINK_15/assets.xml" />
    <include file="./assets/LINK_16/assets.xml" />
    <include file="./assets/LINK_17/assets.xml" />
    <include file="./assets/LINK_18/assets.xml" />
    <include file="./assets/LINK_19_V1.1/assets.xml" />
    <include file="./assets/LINK_20_V1.1/assets.xml" />
    <include file="./assets/NECK_0/assets.xml" />
    <include file="./assets/NECK_1/assets.xml" />
    <include file="./assets/NECK_2/assets.xml" />
  </asset>

  <worldbody>
    <geom name="floor" pos="0 0 0" size="0 0 .25" type="plane" material="plane" condim="1"
      solimp="0.95 0.99 0.001 0.5 2" friction="0.05 0.001 0.05" />
    <light directional="true" diffuse=".8 .8 .8" specular="0 0 0" pos="0 0 5" dir="0 0 -1" castshadow="false" />

    <body name="base">
      <inertial pos="-0.0615794 -0.00142271 0.135139" quat="0.00383057 0.733861 -0.00742942 0.679248" mass="60.0804" diaginertia="3.77525 2.99424 1.36264" />
      <joint name="world_j" type="free" limited="false" actuatorfrclimited="false" />
      <!-- <geom mesh="base_0" material="10,10,10" class="visual"/> -->
      <geom mesh="base_1" material="10,10,10" class="visual"/>
      <geom mesh="base_2" material="25,25,25" class="visual"/>
      <geom mesh="base_3" material="10,10,10" class="visual"/>
      <geom mesh="base_4" material="25,25,25" class="visual"/>
      <geom mesh="base_5" material="10,10,10" class="visual"/>
      <geom mesh="base_6" material="10,10,10" class="visual"/>
      <geom mesh="base_7" material="10,10,10" class="visual"/>
      <geom mesh="base_collision_0" rgba="0.47443137029593063 0.5071961225019395 0.4054609282645495 1" class="collision"/>
      <geom mesh="base_collision_1" rgba="0.10649269766026681 0.42876736888325817 0.7566837060614543 1" class="collision"/>
      <geom mesh="base_collision_2" rgba="0.34981930395063776 0.6208250713239639 0.8829746511774064 1" class="collision"/>
      <geom mesh="base_collision_3" rgba="0.20040489475695322 0.8237098645646483 0.020445880212983214 1" class="collision"/>
      <geom mesh="base_collision_4" rgba="0.48064144573014755 0.0779259234946974 0.009393260769195111 1" class="collision"/>
      <geom mesh="base_collision_5" rgba="0.33933951457431855 0.028676523093757345 0.16987220678928072 1" class="collision"/>
      <geom mesh="base_collision_6" rgba="0.3814866860623062 0.7647643056432338 0.8613185029645932 1" class="collision"/>
      <geom mesh="base_collision_7" rgba="0.29521040697764833 0.31859853752304146 0.16490815298829364 1" class="collision"/>
      <geom mesh="base_collision_8" rgba="0.33798237412958976 0.07644680480886368 0.38427134979958644 1" class="collision"/>
      <geom mesh="base_collision_9" rgba="0.12763771969426685 0.7269089503224114 0.2004027769936012 1" class="collision"/>
      <geom mesh="base_collision_10" rgba="0.37656685756837316 0.757498525478413 0.9725164296684303 1" class="collision"/>
      <geom mesh="base_collision_11" rgba="0.4759845654719944 0.35869443873570495 0.3058141529352161 1" class="collision"/>
      <geom mesh="base_collision_12" rgba="0.7355851415321661 0.25541957522773895 0.01843180977971315 1" class="collision"/>
      <geom mesh="base_collision_13" rgba="0.7607967120028142 0.3630449563255228 0.5771226108454652 1" class="collision"/>
      <geom mesh="base_collision_14" rgba="0.11225377281046867 0.5514642236151078 0.06492601097124617 1" class="collision"/>
      <geom mesh="base_collision_15" rgba="0.720535135420044 0.8543806047103601 0.4873569229309437 1" class="collision"/>
      <geom mesh="base_collision_16" rgba="0.8836480174001834 0.9351835127549816 0.06286369303475214 1" class="collision"/>
      <geom mesh="base_collision_17" rgba="0.1150914128951589 0.05745679405209303 0.22920536538704162 1" class="collision"/>
      <geom mesh="base_collision_18" rgba="0.26139769060671136 0.5804372689547266 0.5743531360967314 1" class="collision"/>
      <geom mesh="base_collision_19" rgba="0.8884976812764968 0.8543699236805513 0.6916410764262245 1" class="collision"/>
      <geom mesh="base_collision_20" rgba="0.8529737858817401 0.15732769164064486 0.14547266564202643 1" class="collision"/>
      <geom mesh="base_collision_21" rgba="0.016816182704456173 0.9899489472887707 0.770525058524904 1" class="collision"/>
      <geom mesh="base_collision_22" rgba="0.7553864073358372 0.27958623158901375 0.5440204871383941 1" class="collision"/>
      <geom mesh="base_collision_23" rgba="0.549122690558965 0.9885080144649869 0.3683057881255004 1" class="collision"/>
      <geom mesh="base_collision_24" rgba="0.30846504916559314 0.6083509485967821 0.09510666235240939 1" class="collision"/>
      <geom mesh="base_collision_25" rgba="0.17462436409705417 0.7567909905376284 0.048082003379900096 1" class="collision"/>
      <geom mesh="base_collision_26" rgba="0.9452910189801935 0.0983039401393534 0.8013812680753838 1" class="collision"/>
      <geom mesh="base_collision_27" rgba="0.45016675465333356 0.3408986675615572 0.008205447104381203 1" class="collision"/>
      <geom mesh="base_collision_28" rgba="0.3676432207040523 0.6644835754131435 0.8864885702275704 1" class="collision"/>
      <geom mesh="base_collision_29" rgba="0.6722849561302315 0.5439289158518115 0.592246671490183 1" class="collision"/>
      <geom mesh="base_collision_30" rgba="0.3094125861994734 0.8492747079813054 0.03444028783708897 1" class="collision"/>
      <geom mesh="base_collision_31" rgba="0.36318505575764604 0.5550670796754509 0.27863674978401265 1" class="collision"/>
      <geom mesh="base_collision_32" rgba="0.49610426576393496 0.7659477336326036 0.030776256807961477 1" class="collision"/>
      <geom mesh="base_collision_33" rgba="0.21779966429214292 0.21606926789252145 0.11879662015808634 1" class="collision"/>
      <geom mesh="base_collision_34" rgba="0.1506226696835089 0.31899343051474316 0.7172970944914602 1" class="collision"/>
      <geom mesh="base_collision_35" rgba="0.8964600827491683 0.8545650015920937 0.9039199739729652 1" class="collision"/>
      <geom mesh="base_collision_36" rgba="0.38532527210592715 0.7294213707872802 0.21939580006392956 1" class="collision"/>
      <geom mesh="base_collision_37" rgba="0.18405561300860696 0.5918311347230868 0.8640781153691867 1" class="collision"/>
      <geom mesh="base_collision_38" rgba="0.9726839333066409 0.19834318385525584 0.954488176279344 1" class="collision"/>
      <geom mesh="base_collision_39" rgba="0.4802121735826804 0.8633353552636955 0.56462527133279 1" class="collision"/>
      <geom mesh="base_collision_40" rgba="0.477803277434767 0.45963104147935474 0.21416223502484522 1" class="collision"/>
      <geom mesh="base_collision_41" rgba="0.7467939052572887 0.9758386562771371 0.6904660775068907 1" class="collision"/>
      <geom mesh="base_collision_42" rgba="0.8428598651773059 0.5829934561748474 0.48800895310919024 1" class="collision"/>
      <geom mesh="base_collision_43" rgba="0.591054378244413 0.9855379373601043 0.10776398616850835 1" class="collision"/>
      <geom mesh="base_collision_44" rgba="0.7575153518524336 0.9523462735899991 0.5207521926266536 1" class="collision"/>
      <geom mesh="base_collision_45" rgba="0.08917994494102044 0.6088988125885139 0.7515392554636602 1" class="collision"/>
      <geom mesh="base_collision_46" rgba="0.17648471143467082 0.6668347568824035 0.03530327746847517 1" class="collision"/>
      <geom mesh="base_collision_47" rgba="0.8063660446874946 0.6006996237824759 0.7314090446634672 1" class="collision"/>
      <geom mesh="base_collision_48" rgba="0.7470894627296021 0.21537570510675086 0.9314865593372674 1" class="collision"/>
      <geom mesh="base_collision_49" rgba="0.4659921822654002 0.5092361073917818 0.2604416458358466 1" class="collision"/>
      <geom mesh="base_collision_50" rgba="0.0768383097155525 0.6092599560076477 0.7102819390416422 1" class="collision"/>
      <geom mesh="base_collision_51" rgba="0.8092415393867985 0.4151998562183028 0.9511448258736045 1" class="collision"/>
      <geom mesh="base_collision_52" rgba="0.369413703427539 0.8450804591720302 0.4464558705232293 1" class="collision"/>
      <geom mesh="base_collision_53" rgba="0.396903175667058 0.9103755294928525 0.37664549891305654 1" class="collision"/>
      <geom mesh="base_collision_54" rgba="0.7090147687623098 0.2388895205857855 0.6015099840280514 1" class="collision"/>
      <geom mesh="base_collision_55" rgba="0.6039302255664575 0.9619598613879615 0.9920893828427243 1" class="collision"/>
      <geom mesh="base_collision_56" rgba="0.8018514891768304 0.3888860946248295 0.8110682548550211 1" class="collision"/>
      <geom mesh="base_collision_57" rgba="0.5551700137892268 0.5550896294916594 0.5115130793466948 1" class="collision"/>
      <geom mesh="base_collision_58" rgba="0.3528672152522273 0.764846315280213 0.06057895774528732 1" class="collision"/>
      <geom mesh="base_collision_59" rgba="0.8615719788744228 0.8100043746463377 0.38070226799414597 1" class="collision"/>
      <geom mesh="base_collision_60" rgba="0.5678377190857947 0.40602841753536567 0.3267168933629566 1" class="collision"/>
      <geom mesh="base_collision_61" rgba="0.6559819811191501 0.011733010676899691 0.17574097213956663 1" class="collision"/>
      <geom mesh="base_collision_62" rgba="0.4862209721088384 0.8809469672684094 0.9847601141621556 1" class="collision"/>
      <geom mesh="base_collision_63" rgba="0.7034463183486684 0.39058571349071947 0.9822110912086682 1" class="collision"/>
      <geom mesh="base_collision_64" rgba="0.5011294120273466 0.5075324085899493 0.9948516667160671 1" class="collision"/>
      <geom mesh="base_collision_65" rgba="0.08100721057501303 0.36814435590277594 0.6260803353812179 1" class="collision"/>
      <geom mesh="base_collision_66" rgba="0.8396715895564676 0.7476077418458109 0.635092828708793 1" class="collision"/>

      <body name="wheel_fr_link" pos="0.243 -0.245 0.076">
        <inertial pos="-0.00010511 0.0009458 0" quat="0.707046 0 0 0.707168" mass="2.5441" diaginertia="0.00616429 0.00470985 0.00470754" />
        <joint name="wheel_fr" pos="0 0 0" axis="0 1 0" limited="false" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" material="191,191,191" class="visual" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" class="collision" />
      </body>
      <body name="wheel_fl_link" pos="0.243 0.245 0.076">
        <inertial pos="-0.00010433 -0.00094577 0" quat="0.707168 0 0 0.707046" mass="2.54418" diaginertia="0.00616468 0.00471013 0.00470782" />
        <joint name="wheel_fl" pos="0 0 0" axis="0 1 0" limited="false" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" material="191,191,191" class="visual" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" class="collision" />
      </body>
      <body name="wheel_rr_link" pos="-0.247 -0.245 0.076">
        <inertial pos="-0.00010511 0.0009458 0" quat="0.707046 0 0 0.707168" mass="2.5441" diaginertia="0.00616429 0.00470985 0.00470754" />
        <joint name="wheel_rr" pos="0 0 0" axis="0 1 0" limited="false" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" material="191,191,191" class="visual" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" class="collision" />
      </body>
      <body name="wheel_rl_link" pos="-0.247 0.245 0.076">
        <inertial pos="-0.00010433 -0.00094577 0" quat="0.707168 0 0 0.707046" mass="2.54418" diaginertia="0.00616468 0.00471013 0.00470782" />
        <joint name="wheel_rl" pos="0 0 0" axis="0 1 0" limited="false" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" material="191,191,191" class="visual" />
        <geom type="cylinder" size="0.076 0.035" quat="0.707107 0.707107 0 0" class="collision" />
      </body>

      <body name="link_torso_0" pos="0 0 0.2965">
        <inertial pos="-0.0884841 0.00021367 4.6e-07" quat="0.443798 0.550483 -0.443815 0.55049" mass="2.24282" diaginertia="0.0189253 0.0143368 0.00985172" />
        <joint name="torso_0" pos="0 0 0" axis="1 0 0" limited="true" range="-0.261799 0.261799" />
        <geom material="254,254,255" mesh="LINK_1" class="visual" />
  <geom mesh="LINK_1_collision_0" rgba="0.003354431611406139 0.4641042987017786 0.34132126111888217 1" class="collision" />
  <geom mesh="LINK_1_collision_1" rgba="0.0627148624281123 0.07060176588948286 0.9415665229314217 1" class="collision" />
  <geom mesh="LINK_1_collision_2" rgba="0.2264732965303896 0.6013866089381257 0.36690619391865464 1" class="collision" />
  <geom mesh="LINK_1_collision_3" rgba="0.34860545525516895 0.3253431138929639 0.8741533837311316 1" class="collision" />
  <geom mesh="LINK_1_collision_4" rgba="0.6986533107777476 0.07448914640550919 0.24774453719973544 1" class="collision" />
  <geom mesh="LINK_1_collision_5" rgba="0.395168224113259 0.9314412968084643 0.4583033382231979 1" class="collision" />
  <geom mesh="LINK_1_collision_6" rgba="0.4242296897862383 0.3213022875027003 0.8073715757451216 1" class="collision" />
  <geom mesh="LINK_1_collision_7" rgba="0.6654233177492804 0.9208819782634088 0.5608825197402129 1" class="collision" />
  <geom mesh="LINK_1_collision_8" rgba="0.5013940577990441 0.929683560711256 0.22662347774129088 1" class="collision" />
  <geom mesh="LINK_1_collision_9" rgba="0.40315885295466924 0.6445296399823477 0.1415359688420449 1" class="collision" />
        <geom size="0.105 0.115" pos="-0.115 0 0" quat="0.707105 0 0.707108 0" class="in-model-collision" />

        <body name="link_torso_1">
          <inertial pos="0.00728955 -0.0172852 0.0691138" quat="0.997768 -0.0453891 0.0382115 -0.0306483" mass="9.72163" diaginertia="0.149421 0.139376 0.0275059" />
          <joint name="torso_1" pos="0 0 0" axis="0 1 0" limited="true" range="-0.523599 1.5708" />
          <geom mesh="LINK_2_0" material="0,0,0" class="visual"/>
  <geom mesh="LINK_2_1" material="254,254,255" class="visual"/>
  <geom mesh="LINK_2_collision_0" rgba="0.9881459562948371 0.07911082886383558 0.5025785339367144 1" class="collision"/>
  <geom mesh="LINK_2_collision_1" rgba="0.1428355798649732 0.9783507266023447 0.6931488883030398 1" class="collision"/>
  <geom mesh="LINK_2_collision_2" rgba="0.3701911826631461 0.06890323459150216 0.8448797650472752 1" class="collision"/>
  <geom mesh="LINK_2_collision_3" rgba="0.43474642461226254 0.20082670826759974 0.8792419737847551 1" class="collision"/>
  <geom mesh="LINK_2_collision_4" rgba="0.04253283046782341 0.6312111764858562 0.5414332435923888 1" class="collision"/>
  <geom mesh="LINK_2_collision_5" rgba="0.3995210352065226 0.844109225340515 0.5009928549233867 1" class="collision"/>
  <geom mesh="LINK_2_collision_6" rgba="0.21342067918584184 0.5610178887167844 0.14918585526503447 1" class="collision"/>
  <geom mesh="LINK_2_collision_7" rgba="0.7896281242162154 0.7152938730152412 0.2768609103698326 1" class="collision"/>
  <geom mesh="LINK_2_collision_8" rgba="0.21985764849650125 0.15043083220464526 0.27813716500936914 1" class="collision"/>
  <geom mesh="LINK_2_collision_9" rgba="0.06321257990868934 0.02044927081535841 0.43071350113986273 1" class="collision"/>
  <geom mesh="LINK_2_collision_10" rgba="0.6966878125971657 0.08255161158894375 0.8894816866111139 1" class="collision"/>
  <geom mesh="LINK_2_collision_11" rgba="0.7289401515828611 0.53670922245262 0.4587863828061214 1" class="collision"/>
  <geom mesh="LINK_2_collision_12" rgba="0.9791838594509268 0.9497993006726081 0.7563116778928641 1" class="collision"/>
  <geom mesh="LINK_2_collision_13" rgba="0.3125777237068552 0.5057010731403757 0.07399624280794004 1" class="collision"/>
  <geom mesh="LINK_2_collision_14" rgba="0.40021017565283834 0.14445007688673683 0.6569931909659222 1" class="collision"/>
  <geom mesh="LINK_2_collision_15" rgba="0.8169318591502656 0.09629877760567818 0.8868824664176913 1" class="collision"/>
  <geom mesh="LINK_2_collision_16" rgba="0.13038430359387154 0.277917483090487 0.5504215566978491 1" class="collision"/>
          <geom size="0.115 0.11" pos="0.01 0 0.24" class="in-model-collision" />
          <body name="link_torso_2" pos="0 0 0.35">
            <inertial pos="0.00653835 -0.0176954 0.0563658" quat="0.99687 -0.052526 0.0433482 -0.0401474" mass="9.21692" diaginertia="0.12242 0.116748 0.0292915" />
            <joint name="torso_2" pos="0 0 0" axis="0 1 0" limited="true" range="-2.61799 1.5708" />
            <geom mesh="LINK_3_0" material="10,10,10" class="visual" />
  <geom mesh="LINK_3_1" material="254,254,255" class="visual" />
  <geom mesh="LINK_3_collision_0" rgba="0.4453304917538988 0.5771457137268626 0.9389107164272744 1" class="collision" />
  <geom mesh="LINK_3_collision_1" rgba="0.12771142371276123 0.9754107075319657 0.857006355271221 1" class="collision" />
  <geom mesh="LINK_3_collision_2" rgba="0.2863095366676718 0.6520032833322335 0.853761866234779 1" class="collision" />
  <geom mesh="LINK_3_collision_3" rgba="0.3418200776524929 0.08272541971440417 0.05716859360787008 1" class="collision" />
  <geom mesh="LINK_3_collision_4" rgba="0.1163825365826262 0.1658207359497028 0.6973858174934349 1" class="collision" />
  <geom mesh="LINK_3_collision_5" rgba="0.7363413957395227 0.7293621298121133 0.5105197372640695 1" class="collision" />
  <geom mesh="LINK_3_collision_6" rgba="0.4648596972400414 0.41182167309481976 0.9474740188974323 1" class="collision" />
  <geom mesh="LINK_3_collision_7" rgba="0.4582918361693915 0.4799450739194848 0.4027804471770947 1" class="collision" />
  <geom mesh="LINK_3_collision_8" rgba="0.4809196750208582 0.21461677758234288 0.4073097322100774 1" class="collision" />
  <geom mesh="LINK_3_collision_9" rgba="0.3752735485848452 0.15184291075307688 0.10930959301306509 1" class="collision" />
  <geom mesh="LINK_3_collision_10" rgba="0.6412913279055777 0.5859056248183729 0.3277397922474614 1" class="collision" />
  <geom mesh="LINK_3_collision_11" rgba="0.9477771981552469 0.5167121409333437 0.7950260438467323 1" class="collision" />
            <geom size="0.095 0.08" pos="0.025 0 0.23" class="in-model-collision" />
            <body name="link_torso_3" pos="0 0 0.35">
              <inertial pos="-0.00574156 -0.0172598 5.61e-05" quat="0.0913806 0.682262 -0.18841 0.700478" mass="4.18679" diaginertia="0.00955618 0.00946572 0.00832635" />
              <joint name="torso_3" pos="0 0 0" axis="0 1 0" limited="true" range="-0.785398 1.5708" />
              <geom material="10,10,10" mesh="LINK_4" class="visual" />
  <geom mesh="LINK_4_collision_0" rgba="0.5700440592879247 0.23227281560614943 0.18401756793997814 1" class="collision" />
  <geom mesh="LINK_4_collision_1" rgba="0.38415754152761006 0.41699647672996565 0.11560373273673785 1" class="collision" />
  <geom mesh="LINK_4_collision_2" rgba="0.8049744670257315 0.6889055483397964 0.10278892838911258 1" class="collision" />
  <geom mesh="LINK_4_collision_3" rgba="0.6370698475384632 0.9350524528814796 0.7722069879504571 1" class="collision" />
  <geom mesh="LINK_4_collision_4" rgba="0.9566793370245695 0.2228145858533469 0.5914910911563199 1" class="collision" />
  <geom mesh="LINK_4_collision_5" rgba="0.706035602089316 0.41000418129689553 0.30548597045881354 1" class="collision" />
  <geom mesh="LINK_4_collision_6" rgba="0.32129755611944244 0.2794901555843359 0.38850926804213404 1" class="collision" />
  <geom mesh="LINK_4_collision_7" rgba="0.47423181778200363 0.12353600242090368 0.8846272192870264 1" class="collision" />
  <geom mesh="LINK_4_collision_8" rgba="0.3021784444387302 0.13843421354683572 0.5087754978615563 1" class="collision" />
  <geom mesh="LINK_4_collision_9" rgba="0.059065929633765224 0.03852301424454074 0.4292638631487584 1" class="collision" />
  <geom mesh="LINK_4_collision_10" rgba="0.29049326173439705 0.3635279641499557 0.5249167358441088 1" class="collision" />
  <geom mesh="LINK_4_collision_11" rgba="0.23454681880612227 0.994336604023588 0.8086707766123641 1" class="collision" />
  <geom mesh="LINK_4_collision_12" rgba="0.5742945319062052 0.661842529498812 0.7559380562210938 1" class="collision" />
  <geom mesh="LINK_4_collision_13" rgba="0.15560344943264748 0.032045918624061476 0.805468407055723 1" class="collision" />
  <geom mesh="LINK_4_collision_14" rgba="0.32560107816306927 0.5346426074351186 0.35119234349766515 1" class="collision" />
  <geom mesh="LINK_4_collision_15" rgba="0.891099276969463 0.6808199396613235 0.970359321581187 1" class="collision" />
  <geom mesh="LINK_4_collision_16" rgba="0.15632292932983427 0.4257623159479256 0.5305663170528113 1" class="collision" />
  <geom mesh="LINK_4_collision_17" rgba="0.5469180189436573 0.8772068359722345 0.22772253820435628 1" class="collision" />
              <body name="link_torso_4">
                <inertial pos="-0.0909709 5.085e-05 0.0260195" quat="-0.0536434 0.4399 -0.0270045 0.896036" mass="4.45566" diaginertia="0.0255574 0.0255082 0.00942882" />
                <joint name="torso_4" pos="0 0 0" axis="1 0 0" limited="true" range="-0.523599 0.523599" />
                <geom material="10,10,10" mesh="LINK_5" class="visual" />
  <geom mesh="LINK_5_collision_0" rgba="0.12247730860429418 0.06880484814621979 0.5377656082429827 1" class="collision" />
  <geom mesh="LINK_5_collision_1" rgba="0.33148849859264073 0.6251651263024339 0.4339211906043404 1" class="collision" />
  <geom mesh="LINK_5_collision_2" rgba="0.12551027775528045 0.9203082335771967 0.5003641579832226 1" class="collision" />
  <geom mesh="LINK_5_collision_3" rgba="0.9236719764065846 0.8923648840408381 0.5012105240473833 1" class="collision" />
  <geom mesh="LINK_5_collision_4" rgba="0.7185805021910587 0.6163526268160466 0.2726040996933101 1" class="collision" />
  <geom mesh="LINK_5_collision_5" rgba="0.33560666661592686 0.8003924819444763 0.8239291052746556 1" class="collision" />
  <geom mesh="LINK_5_collision_6" rgba="0.4576706949342202 0.727173277405441 0.7611370155947887 1" class="collision" />
  <geom mesh="LINK_5_collision_7" rgba="0.9792965391802108 0.7048402601391198 0.33756562658409306 1" class="collision" />
  <geom mesh="LINK_5_collision_8" rgba="0.3989610695155723 0.5854161317735432 0.9361419219813595 1" class="collision" />
  <geom mesh="LINK_5_collision_9" rgba="0.9534236519076329 0.30100766265612133 0.6980177281592306 1" class="collision" />
  <geom mesh="LINK_5_collision_10" rgba="0.3727506463059531 0.3751332928135902 0.31483743517150364 1" class="collision" />
  <geom mesh="LINK_5_collision_11" rgba="0.7675491824291981 0.2711626558440303 0.5248366925976301 1" class="collision" />
  <geom mesh="LINK_5_collision_12" rgba="0.1775624675715769 0.5728330454431706 0.5992047954454301 1" class="collision" />
  <geom mesh="LINK_5_collision_13" rgba="0.010528020802697435 0.71866567712634 0.4993061113810454 1" class="collision" />
  <geom mesh="LINK_5_collision_14" rgba="0.8905972224204296 0.4804237047112664 0.33703634672738836 1" class="collision" />
  <geom mesh="LINK_5_collision_15" rgba="0.24604401347648708 0.6811119290951191 0.9158100093779314 1" class="collision" />
  <geom mesh="LINK_5_collision_16" rgba="0.8638935287378647 0.3844494517571069 0.18799277162665562 1" class="collision" />
  <geom mesh="LINK_5_collision_17" rgba="0.15894076937471757 0.2979366120949839 0.09662698271839754 1" class="collision" />
  <geom mesh="LINK_5_collision_18" rgba="0.31052109506127334 0.8682404338559699 0.8897689857754832 1" class="collision" />
  <geom mesh="LINK_5_collision_19" rgba="0.5555966799311239 0.4284523767681241 0.2782356402367031 1" class="collision" />
  <geom mesh="LINK_5_collision_20" rgba="0.7720731587835912 0.6372725362590798 0.6187970202336551 1" class="collision" />
  <geom mesh="LINK_5_collision_21" rgba="0.4213808464146873 0.6676414628159499 0.7761926773945467 1" class="collision" />
  <geom mesh="LINK_5_collision_22" rgba="0.9448415062548549 0.6403453456219188 0.922157552361394 1" class="collision" />
  <geom mesh="LINK_5_collision_23" rgba="0.2610534361986432 0.10551649907061134 0.37719096838785304 1" class="collision" />
                <geom size="0.105 0.1" pos="-0.07 0 0.0385" quat="0.707105 0 0.707108 0" class="in-model-collision" />
                <body name="link_torso_5" pos="0 0 0.309427">
                  <inertial pos="-0.03419752 0.00073431 -0.02659420" mass="14.73283950" fullinertia="0.23934353 0.23140544 0.18873182 0.00158316 0.02926509 0.00018390" />
                  <joint name="torso_5" pos="0 0 0" axis="0 0 1" limited="true" range="-1.5708 1.5708" />
                  <geom mesh="LINK_6_0" material="254,254,255_LINK_6" class="visual"/>
  <geom mesh="LINK_6_1" material="191,191,191" class="visual"/>
  <geom mesh="LINK_6_3" material="178,0,0" class="visual"/>
  <geom mesh="LINK_6_4" material="10,10,10_LINK_6" class="visual"/>
  <geom mesh="LINK_6_5" material="254,254,255_LINK_6" class="visual"/>
  <geom mesh="LINK_6_collision_0" rgba="0.6709503214607085 0.8037288402857271 0.925704659678583 1" class="collision"/>
  <geom mesh="LINK_6_collision_1" rgba="0.5828401371695245 0.5749175828688218 0.6983501330391725 1" class="collision"/>
  <geom mesh="LINK_6_collision_2" rgba="0.5634966871976356 0.3614274288019803 0.5510355308355874 1" class="collision"/>
  <geom mesh="LINK_6_collision_3" rgba="0.9178080768767729 0.07012213732277639 0.0969447953989927 1" class="collision"/>
  <geom mesh="LINK_6_collision_4" rgba="0.5014650898023222 0.43807309918961757 0.8929177671516969 1" class="collision"/>
  <geom mesh="LINK_6_collision_5" rgba="0.03352671176446531 0.7960623854170548 0.18861922063678116 1" class="collision"/>
  <geom mesh="LINK_6_collision_6" rgba="0.15205463109232187 0.4799651947023341 0.3468453346494077 1" class="collision"/>
  <geom mesh="LINK_6_collision_7" rgba="0.8499232971759622 0.6547967961054879 0.31569395456821747 1" class="collision"/>
  <geom mesh="LINK_6_collision_8" rgba="0.2823981359606954 0.21881780217668967 0.9770295783623295 1" class="collision"/>
  <geom mesh="LINK_6_collision_9" rgba="0.846622762625669 0.077490479500959 0.45662169843505307 1" class="collision"/>
  <geom mesh="LINK_6_collision_10" rgba="0.1852815918171382 0.09745871270288353 0.21106425317914723 1" class="collision"/>
  <geom mesh="LINK_6_collision_11" rgba="0.7387570107395375 0.118983555806221 0.07649165677287528 1" class="collision"/>
  <geom mesh="LINK_6_collision_12" rgba="0.856658828235405 0.0014167822179071976 0.37736044157260784 1" class="collision"/>
  <geom mesh="LINK_6_collision_13" rgba="0.7560166523469104 0.8700416304068977 0.1305256965906656 1" class="collision"/>
  <geom mesh="LINK_6_collision_14" rgba="0.9464863778681265 0.9551390433880287 0.424804094983545 1" class="collision"/>
  <geom mesh="LINK_6_collision_15" rgba="0.3433594483501915 0.17153005690397072 0.8743481769904553 1" class="collision"/>
  <geom mesh="LINK_6_collision_16" rgba="0.7862115326895075 0.29261659701787235 0.8206320843155468 1" class="collision"/>
  <geom mesh="LINK_6_collision_17" rgba="0.37714439450882253 0.5029187012148818 0.4486412457145892 1" class="collision"/>
  <geom mesh="LINK_6_collision_18" rgba="0.2804701169882742 0.7135782645033533 0.6976416029393271 1" class="collision"/>
  <geom mesh="LINK_6_collision_19" rgba="0.9432581107957514 0.8744274272807881 0.48152303418150355 1" class="collision"/>
  <geom mesh="LINK_6_collision_20" rgba="0.43061260920098765 0.6385545264716179 0.5602326800789124 1" class="collision"/>
  <geom mesh="LINK_6_collision_21" rgba="0.24362653304702964 0.4396127361840564 0.49789114259457445 1" class="collision"/>
  <geom mesh="LINK_6_collision_22" rgba="0.3804343410248313 0.493699641305266 0.6609488446252432 1" class="collision"/>
  <geom mesh="LINK_6_collision_23" rgba="0.6375857137609202 0.01933050677268422 0.3117351269482964 1" class="collision"/>
  <geom mesh="LINK_6_collision_24" rgba="0.13086516281412086 0.9834275971133252 0.539341143565889 1" class="collision"/>
  <geom mesh="LINK_6_collision_25" rgba="0.05409817858567045 0.030628267568407974 0.6557816131255686 1" class="collision"/>
  <geom mesh="LINK_6_collision_26" rgba="0.22650879616469344 0.7779065893877328 0.5532291227795272 1" class="collision"/>
  <geom mesh="LINK_6_collision_27" rgba="0.21496557118655268 0.5663637376931322 0.8256287371254198 1" class="collision"/>
  <geom mesh="LINK_6_collision_28" rgba="0.6618974912960951 0.12362306849321936 0.8751153895668373 1" class="collision"/>
  <geom mesh="LINK_6_collision_29" rgba="0.801095586299634 0.43759114892291184 0.18121411507390428 1" class="collision"/>
  <geom mesh="LINK_6_collision_30" rgba="0.4134631282957053 0.9892738435429367 0.23768868470920335 1" class="collision"/>
  <geom mesh="LINK_6_collision_31" rgba="0.285717913719883 0.9044601882087984 0.7630675626325074 1" class="collision"/>
  <geom mesh="LINK_6_collision_32" rgba="0.07569211458324299 0.08169936512976883 0.15608793130563547 1" class="collision"/>
  <geom mesh="LINK_6_collision_33" rgba="0.7211938997466494 0.46515200726047035 0.6794425935690741 1" class="collision"/>
  <geom mesh="LINK_6_collision_34" rgba="0.8801309700186924 0.47038167681457 0.7682830159083427 1" class="collision"/>
  <geom mesh="LINK_6_collision_35" rgba="0.09002435313151658 0.28546788206084717 0.6620990448520664 1" class="collision"/>
  <geom mesh="LINK_6_collision_36" rgba="0.6184266383897025 0.7590405084184174 0.9367504882219035 1" class="collision"/>
  <geom mesh="LINK_6_collision_37" rgba="0.13843651747473662 0.690164664144518 0.5228021107194506 1" class="collision"/>
  <geom mesh="LINK_6_collision_38" rgba="0.7215252472541399 0.21348669299684997 0.6542636263114993 1" class="collision"/>
  <geom mesh="LINK_6_collision_39" rgba="0.6464441581037946 0.48877505525140963 0.6212495491521446 1" class="collision"/>
  <geom mesh="LINK_6_collision_40" rgba="0.17049788333615423 0.3021462843839957 0.484657722743981 1" class="collision"/>
  <geom mesh="LINK_6_collision_41" rgba="0.11618455737361244 0.05027516406691901 0.26081670505766885 1" class="collision"/>
  <geom mesh="LINK_6_collision_42" rgba="0.15273429400906202 0.5510240627027884 0.18035655382444993 1" class="collision"/>
  <geom mesh="LINK_6_collision_43" rgba="0.10702740966635393 0.12348494082856065 0.6058080380162242 1" class="collision"/>
  <geom mesh="LINK_6_collision_44" rgba="0.9308078235280363 0.5868739367899619 0.7027993632858838 1" class="collision"/>
  <geom mesh="LINK_6_collision_45" rgba="0.8130454937778764 0.8537877773532402 0.40462588041196734 1" class="collision"/>
  <geom mesh="LINK_6_collision_46" rgba="0.18160753699478516 0.15256885270243348 0.8306176803864568 1" class="collision"/>
  <geom mesh="LINK_6_collision_47" rgba="0.6304090475518735 0.8199860972889249 0.8282614614027203 1" class="collision"/>
  <geom mesh="LINK_6_collision_48" rgba="0.8009568300102382 0.464041331527665 0.041206820372034936 1" class="collision"/>
  <geom mesh="LINK_6_collision_49" rgba="0.8732510480410887 0.03781485090519121 0.8519333482224344 1" class="collision"/>
  <geom mesh="LINK_6_collision_50" rgba="0.34094331293594415 0.44564700056883433 0.19630620800266052 1" class="collision"/>
  <geom mesh="LINK_6_collision_51" rgba="0.7012320940696767 0.42582011319931556 0.5553463826164441 1" class="collision"/>
  <geom mesh="LINK_6_collision_52" rgba="0.2812757696702223 0.6769905640597381 0.1740432068777168 1" class="collision"/>
  <geom mesh="LINK_6_collision_53" rgba="0.3559979972877312 0.9214980828276246 0.14103197132884515 1" class="collision"/>
  <geom mesh="LINK_6_collision_54" rgba="0.10402663556352953 0.5597059952334469 0.15430873096639397 1" class="collision"/>
  <geom mesh="LINK_6_collision_55" rgba="0.6644102772010835 0.6162026608287876 0.4397048333893512 1" class="collision"/>
  <geom mesh="LINK_6_collision_56" rgba="0.8906011126531793 0.9921957548264166 0.4094284665438793 1" class="collision"/>
  <geom mesh="LINK_6_collision_57" rgba="0.9398234539542402 0.882479377784799 0.5421706475434078 1" class="collision"/>
  <geom mesh="LINK_6_collision_58" rgba="0.2124156152585357 0.5179621868448161 0.9507336383923689 1" class="collision"/>
  <geom mesh="LINK_6_collision_59" rgba="0.8656482674941488 0.5551224571144495 0.32218063131237584 1" class="collision"/>
  <geom mesh="LINK_6_collision_60" rgba="0.15892900325694626 0.37140057499600043 0.5197884561487738 1" class="collision"/>
  <geom mesh="LINK_6_collision_61" rgba="0.7785205282223854 0.20089827213779354 0.9514505002333402 1" class="collision"/>
  <geom mesh="LINK_6_collision_62" rgba="0.6016992288679678 0.7084792452763459 0.3962267769876944 1" class="collision"/>
  <geom mesh="LINK_6_collision_63" rgba="0.9472468089842409 0.4957872988333315 0.23913023445392334 1" class="collision"/>
  <geom mesh="LINK_6_collision_64" rgba="0.9694021077737128 0.32068993827173253 0.9301677645285578 1" class="collision"/>
  <geom mesh="LINK_6_collision_65" rgba="0.3777903740185875 0.337438299482991 0.38081557811905675 1" class="collision"/>
  <geom mesh="LINK_6_collision_66" rgba="0.7498834385258678 0.3567380279765876 0.5143892576835808 1" class="collision"/>
  <geom mesh="LINK_6_collision_67" rgba="0.8960157538433786 0.20012881392410597 0.47796269712033546 1" class="collision"/>
  <geom mesh="LINK_6_collision_68" rgba="0.9097963267511052 0.793162868776128 0.967898221178789 1" class="collision"/>
  <geom mesh="LINK_6_collision_69" rgba="0.38350181792893157 0.2802252359649756 0.7912740684289351 1" class="collision"/>
  <geom mesh="LINK_6_collision_70" rgba="0.020866612374167315 0.32337074020387735 0.13092969628187767 1" class="collision"/>
  <geom mesh="LINK_6_collision_71" rgba="0.9353972925555212 0.23784398638997784 0.02359043705260644 1" class="collision"/>
  <geom mesh="LINK_6_collision_72" rgba="0.7281011051379165 0.3826825304344009 0.7682858461510981 1" class="collision"/>
  <geom mesh="LINK_6_collision_73" rgba="0.21640455428101535 0.5314650607706658 0.4756673085956987 1" class="collision"/>
  <geom mesh="LINK_6_collision_74" rgba="0.7826795946357753 0.870166716487977 0.6529328544025561 1" class="collision"/>
  <geom mesh="LINK_6_collision_75" rgba="0.2736836146709828 0.1431961731630278 0.6051939259287783 1" class="collision"/>
  <geom mesh="LINK_6_collision_76" rgba="0.679679434295437 0.1373142901296759 0.7319354220501509 1" class="collision"/>
  <geom mesh="LINK_6_collision_77" rgba="0.8455725278232267 0.6538302217912965 0.11839413655959663 1" class="collision"/>
  <geom mesh="LINK_6_collision_78" rgba="0.5060669568619082 0.14099341227130902 0.08635364146453473 1" class="collision"/>
  <geom mesh="LINK_6_collision_79" rgba="0.32723117255355405 0.001879354825963797 0.8279524271648545 1" class="collision"/>
  <geom mesh="LINK_6_collision_80" rgba="0.2740653038178855 0.1790012992040707 0.17477833178181612 1" class="collision"/>
  <geom mesh="LINK_6_collision_81" rgba="0.19279416492694856 0.27358237975319666 0.8379162515806708 1" class="collision"/>
  <geom mesh="LINK_6_collision_82" rgba="0.8101691784511086 0.915384043540925 0.08428319400804096 1" class="collision"/>
  <geom mesh="LINK_6_collision_83" rgba="0.7271372323967863 0.34640754093454207 0.08808429382805139 1" class="collision"/>
  <geom mesh="LINK_6_collision_84" rgba="0.03158026062567054 0.6091648184537627 0.18703303540054395 1" class="collision"/>
  <geom mesh="LINK_6_collision_85" rgba="0.7034877895777618 0.7237381580042138 0.3811830789590841 1" class="collision"/>
  <geom mesh="LINK_6_collision_86" rgba="0.9252214594783867 0.44175080440689907 0.6011819574243924 1" class="collision"/>
  <geom mesh="LINK_6_collision_87" rgba="0.978965326656955 0.000621600791357424 0.4086982873070978 1" class="collision"/>
  <geom mesh="LINK_6_collision_88" rgba="0.8843112709212597 0.24501936614128184 0.4556010352374491 1" class="collision"/>
  <geom mesh="LINK_6_collision_89" rgba="0.8010397409250753 0.7568670410154023 0.9709354525538962 1" class="collision"/>
  <geom mesh="LINK_6_collision_90" rgba="0.6937530276761501 0.4756732937112528 0.0395277575195806 1" class="collision"/>
  <geom mesh="LINK_6_collision_91" rgba="0.0774318414275128 0.5350726531329205 0.2871000078289836 1" class="collision"/>
  <geom mesh="LINK_6_collision_92" rgba="0.8730423356374507 0.6175779180022665 0.6281423610919348 1" class="collision"/>
  <geom mesh="LINK_6_collision_93" rgba="0.6755918107390948 0.8204562842971399 0.6705617004571399 1" class="collision"/>
  <geom mesh="LINK_6_collision_94" rgba="0.5982067000423267 0.49764448682076934 0.5417273607402259 1" class="collision"/>
  <geom mesh="LINK_6_collision_95" rgba="0.38211267624866363 0.9104644633128451 0.18234670688387233 1" class="collision"/>
  <geom mesh="LINK_6_collision_96" rgba="0.7732565484561981 0.0970743623407807 0.20089856864624356 1" class="collision"/>
  <geom mesh="LINK_6_collision_97" rgba="0.4413684600457276 0.9195521615982271 0.06631000405896281 1" class="collision"/>
  <geom mesh="LINK_6_collision_98" rgba="0.6502682449387853 0.2529322193443565 0.9778843327160549 1" class="collision"/>
  <geom mesh="LINK_6_collision_99" rgba="0.06260206992547968 0.963953114690304 0.6535410399218334 1" class="collision"/>
  <geom mesh="LINK_6_collision_100" rgba="0.3691698146930037 0.6888939063216503 0.7454104351183448 1" class="collision"/>
  <geom mesh="LINK_6_collision_101" rgba="0.6087254221891207 0.0868021132031177 0.2791157901954463 1" class="collision"/>
  <geom mesh="LINK_6_collision_102" rgba="0.030229126463817257 0.737333796513009 0.6190708158904022 1" class="collision"/>
  <geom mesh="LINK_6_collision_103" rgba="0.7977405915032697 0.5000707390903527 0.9040712193274367 1" class="collision"/>
  <geom mesh="LINK_6_collision_104" rgba="0.4077522684452757 0.3654038090813412 0.5430606132463812 1" class="collision"/>
  <geom mesh="LINK_6_collision_105" rgba="0.7041628215275194 0.5058149549835247 0.4338575574924277 1" class="collision"/>
  <geom mesh="LINK_6_collision_106" rgba="0.8498770053608201 0.3734245755248543 0.5559189918338555 1" class="collision"/>
  <geom mesh="LINK_6_collision_107" rgba="0.47005308477630425 0.19455619349193765 0.7205102471478632 1" class="collision"/>
  <geom mesh="LINK_6_collision_108" rgba="0.5001553070461842 0.5061004930987777 0.0988742448570663 1" class="collision"/>
  <geom mesh="LINK_6_collision_109" rgba="0.17070123930672598 0.628772234832022 0.7574977381849878 1" class="collision"/>
  <geom mesh="LINK_6_collision_110" rgba="0.18584492774804307 0.9609617234589819 0.6699102367395888 1" class="collision"/>
  <geom mesh="LINK_6_collision_111" rgba="0.3815963368270401 0.3445570031918255 0.45562751289489545 1" class="collision"/>
  <geom mesh="LINK_6_collision_112" rgba="0.5039703703784714 0.9943611681125926 0.8224235654472556 1" class="collision"/>
  <geom mesh="LINK_6_collision_113" rgba="0.47758761166513275 0.14082601291486552 0.8440929204828971 1" class="collision"/>
  <geom mesh="LINK_6_collision_114" rgba="0.6344706324945156 0.3327069667864939 0.9062844036118254 1" class="collision"/>
  <geom mesh="LINK_6_collision_115" rgba="0.7100499208000964 0.7163089622281598 0.041693500802977734 1" class="collision"/>
  <geom mesh="LINK_6_collision_116" rgba="0.5730202620233994 0.3094561126710462 0.13388354553678283 1" class="collision"/>
  <geom mesh="LINK_6_collision_117" rgba="0.577129845386699 0.789590486780966 0.24776915938210786 1" class="collision"/>
  <geom mesh="LINK_6_collision_118" rgba="0.5861739023871155 0.8695719530813821 0.6709521065970306 1" class="collision"/>
  <geom mesh="LINK_6_collision_119" rgba="0.05031243047958911 0.5820030424907194 0.12693526338713246 1" class="collision"/>
  <geom mesh="LINK_6_collision_120" rgba="0.89884509578716 0.08452846330802222 0.34358583902588036 1" class="collision"/>
  <geom mesh="LINK_6_collision_121" rgba="0.4978175887155075 0.7233465016852162 0.6494396986182855 1" class="collision"/>
  <geom mesh="LINK_6_collision_122" rgba="0.7013372662172512 0.5049850074164253 0.5164213733703727 1" class="collision"/>
  <geom mesh="LINK_6_collision_123" rgba="0.29155261126219145 0.10970427039067832 0.39203746602271083 1" class="collision"/>
  <geom mesh="LINK_6_collision_124" rgba="0.826344420640125 0.5102284641409194 0.4635212946590298 1" class="collision"/>
  <geom mesh="LINK_6_collision_125" rgba="0.8806419346448341 0.5654143862796739 0.887081160162501 1" class="collision"/>
  <geom mesh="LINK_6_collision_126" rgba="0.6973247888404381 0.5061900574712767 0.18826040273473743 1" class="collision"/>
  <geom mesh="LINK_6_collision_127" rgba="0.6381872453362031 0.04531716977724587 0.29241275659565125 1" class="collision"/>
  <geom mesh="LINK_6_collision_128" rgba="0.2792492860799133 0.006791961554487136 0.5190890419637025 1" class="collision"/>
  <geom mesh="LINK_6_collision_129" rgba="0.05437002947986225 0.6856935633778772 0.10777160247087803 1" class="collision"/>
  <geom mesh="LINK_6_collision_130" rgba="0.11120707886555836 0.24019068733099846 0.11495711718529322 1" class="collision"/>
  <geom mesh="LINK_6_collision_131" rgba="0.6939895855766769 0.45512892546701755 0.6244723871876264 1" class="collision"/>
  <geom mesh="LINK_6_collision_132" rgba="0.4321117212837118 0.43630772976473164 0.33129652902570395 1" class="collision"/>
  <geom mesh="LINK_6_collision_133" rgba="0.1083849829854806 0.5453110678037231 0.5189336657620801 1" class="collision"/>
  <geom mesh="LINK_6_collision_134" rgba="0.08445304226276729 0.7478216561312507 0.8231754010128586 1" class="collision"/>
  <geom mesh="LINK_6_collision_135" rgba="0.09014481588013323 0.6538672631358016 0.03155756187146519 1" class="collision"/>
  <geom mesh="LINK_6_collision_136" rgba="0.5866926924678404 0.32675549210254906 0.6096563454684906 1" class="collision"/>
  <geom mesh="LINK_6_collision_137" rgba="0.8021284010421343 0.5622664800048051 0.10496017896988885 1" class="collision"/>
  <geom mesh="LINK_6_collision_138" rgba="0.16326129917091647 0.1784848963873974 0.24956566079399445 1" class="collision"/>
  <geom mesh="LINK_6_collision_139" rgba="0.4046880961816973 0.648797590160768 0.6639009417459238 1" class="collision"/>
  <geom mesh="LINK_6_collision_140" rgba="0.1103505651477823 0.18982648655333167 0.2509931884345187 1" class="collision"/>
  <geom mesh="LINK_6_collision_141" rgba="0.9314741163402052 0.427148653147141 0.5165500155262234 1" class="collision"/>
  <geom mesh="LINK_6_collision_142" rgba="0.9203990569777839 0.7735786331506168 0.5897868653537728 1" class="collision"/>
  <geom mesh="LINK_6_collision_143" rgba="0.2630356127511241 0.6724474738326033 0.26442767048571736 1" class="collision"/>
  <geom mesh="LINK_6_collision_144" rgba="0.017694753069761537 0.42539432438010827 0.6092171957810002 1" class="collision"/>
  <geom mesh="LINK_6_collision_145" rgba="0.7271816098308244 0.578171748758 0.3104034266366057 1" class="collision"/>
  <geom mesh="LINK_6_collision_146" rgba="0.5655120018502882 0.1818584051415354 0.534246730796275 1" class="collision"/>
  <geom mesh="LINK_6_collision_147" rgba="0.9379055940685679 0.16769539078442408 0.6053073010186587 1" class="collision"/>
  <geom mesh="LINK_6_collision_148" rgba="0.18672811952622692 0.552480128891977 0.6721649855747871 1" class="collision"/>
  <geom mesh="LINK_6_collision_149" rgba="0.8680979441790622 0.4989170264103684 0.815287769009425 1" class="collision"/>
  <geom mesh="LINK_6_collision_150" rgba="0.4477000502997137 0.9255208445495626 0.48691572442804365 1" class="collision"/>
  <geom mesh="LINK_6_collision_151" rgba="0.8250914505100595 0.6092948435377704 0.3214566235527183 1" class="collision"/>
  <geom mesh="LINK_6_collision_152" rgba="0.37955021204222616 0.11918189903128984 0.2921892823209713 1" class="collision"/>
  <geom mesh="LINK_6_collision_153" rgba="0.6567085511199542 0.13817641191134655 0.707249234273341 1" class="collision"/>
  <geom mesh="LINK_6_collision_154" rgba="0.9516680782260356 0.35124271711506516 0.6857222844770557 1" class="collision"/>
  <geom mesh="LINK_6_collision_155" rgba="0.7282114760400321 0.0375537309462024 0.722450387050831 1" class="collision"/>
  <geom mesh="LINK_6_collision_156" rgba="0.7404119337736987 0.3292087471642101 0.6997987004403559 1" class="collision"/>
  <geom mesh="LINK_6_collision_157" rgba="0.5515862201045216 0.5029664721722118 0.23680144152361382 1" class="collision"/>
  <geom mesh="LINK_6_collision_158" rgba="0.8602192300607546 0.08575837170348122 0.3163856327601433 1" class="collision"/>
  <geom mesh="LINK_6_collision_159" rgba="0.8008894653297253 0.43907990792598617 0.4542152078885999 1" class="collision"/>
  <geom mesh="LINK_6_collision_160" rgba="0.08401983816414149 0.7365006044039385 0.4209192653410829 1" class="collision"/>
  <geom mesh="LINK_6_collision_161" rgba="0.13315729545708876 0.6327654521791759 0.6160722492587279 1" class="collision"/>
  <geom mesh="LINK_6_collision_162" rgba="0.6617978797158857 0.9656775338304965 0.8345982110056313 1" class="collision"/>
  <geom mesh="LINK_6_collision_163" rgba="0.27874254455635106 0.09644014331093331 0.5704031819455897 1" class="collision"/>
  <geom mesh="LINK_6_collision_164" rgba="0.36765918583198376 0.3935317646848351 0.9801147560108688 1" class="collision"/>
  <geom mesh="LINK_6_collision_165" rgba="0.2576418263609399 0.7188934094773924 0.15293110388337694 1" class="collision"/>
  <geom mesh="LINK_6_collision_166" rgba="0.461912420670916 0.27809819550817294 0.7129169283290071 1" class="collision"/>
  <geom mesh="LINK_6_collision_167" rgba="0.7258969245991816 0.8847415881707829 0.8487383887382242 1" class="collision"/>
  <geom mesh="LINK_6_collision_168" rgba="0.6339057720006912 0.30653108115673033 0.8319956122266168 1" class="collision"/>
  <geom mesh="LINK_6_collision_169" rgba="0.24694403030420398 0.48779151704894175 0.4057668184338419 1" class="collision"/>
  <geom mesh="LINK_6_collision_170" rgba="0.6235279749413037 0.9663307010737321 0.6743772044546347 1" class="collision"/>
  <geom mesh="LINK_6_collision_171" rgba="0.7014806235854913 0.6607471126164601 0.5825824367615163 1" class="collision"/>
  <geom mesh="LINK_6_collision_172" rgba="0.17189468353339432 0.8893145971536229 0.10925184655935716 1" class="collision"/>
  <geom mesh="LINK_6_collision_173" rgba="0.6817579550522247 0.03916316914490836 0.9756239529613921 1" class="collision"/>
  <geom mesh="LINK_6_collision_174" rgba="0.6204160023440887 0.7250439395743015 0.9383358462517728 1" class="collision"/>
  <geom mesh="LINK_6_collision_175" rgba="0.35607338093516716 0.20037473123696303 0.7266031217014521 1" class="collision"/>
  <geom mesh="LINK_6_collision_176" rgba="0.38616971638143505 0.8773478373408687 0.2002421729308015 1" class="collision"/>
  <geom mesh="LINK_6_collision_177" rgba="0.12497362242898313 0.11230204982820713 0.550192290684778 1" class="collision"/>
  <geom mesh="LINK_6_collision_178" rgba="0.7642550346778645 0.3824300014809411 0.9849639689597542 1" class="collision"/>
  <geom mesh="LINK_6_collision_179" rgba="0.809501992617814 0.3060673085524088 0.42798421347942994 1" class="collision"/>
  <geom mesh="LINK_6_collision_180" rgba="0.1811454614728627 0.4903880498486086 0.5397066228475654 1" class="collision"/>
  <geom mesh="LINK_6_collision_181" rgba="0.447629659250238 0.9628939784498133 0.18324387120302366 1" class="collision"/>
  <geom mesh="LINK_6_collision_182" rgba="0.9390767368265458 0.27437757536018526 0.14088417981670542 1" class="collision"/>
  <geom mesh="LINK_6_collision_183" rgba="0.0664407013163667 0.6808702049586103 0.4522225079305904 1" class="collision"/>
  <geom mesh="LINK_6_collision_184" rgba="0.749190791172401 0.8438681387483804 0.013637758937600553 1" class="collision"/>
  <geom mesh="LINK_6_collision_185" rgba="0.45228957420956717 0.15352427207228014 0.6780892762360401 1" class="collision"/>
  <geom mesh="LINK_6_collision_186" rgba="0.46632424395607674 0.018116266371646317 0.9552358192864099 1" class="collision"/>
  <geom mesh="LINK_6_collision_187" rgba="0.1937001634856942 0.2828312683335681 0.44300543429046746 1" class="collision"/>
  <geom mesh="LINK_6_collision_188" rgba="0.3954420265387869 0.604883200096992 0.540556111423097 1" class="collision"/>
  <geom mesh="LINK_6_collision_189" rgba="0.3005862690080522 0.6660735962064541 0.8903368912540277 1" class="collision"/>
  <geom mesh="LINK_6_collision_190" rgba="0.5422403385778316 0.40765802085193426 0.9307376517915951 1" class="collision"/>
  <geom mesh="LINK_6_collision_191" rgba="0.6210317669278106 0.48729310032955475 0.695156578808909 1" class="collision"/>
  <geom mesh="LINK_6_collision_192" rgba="0.28202242522873344 0.7637554203387151 0.25721325163443454 1" class="collision"/>
  <geom mesh="LINK_6_collision_193" rgba="0.2003221286018434 0.6104191543007038 0.8422370107933321 1" class="collision"/>
  <geom mesh="LINK_6_collision_194" rgba="0.7346468607922384 0.6517992861603729 0.821082462612397 1" class="collision"/>
  <geom mesh="LINK_6_collision_195" rgba="0.11135896264060241 0.8807936570387358 0.4311426867783723 1" class="collision"/>
  <geom mesh="LINK_6_collision_196" rgba="0.34372028240604857 0.5271341091834916 0.4415242044106956 1" class="collision"/>
  <geom mesh="LINK_6_collision_197" rgba="0.06633168969799874 0.9566535977800832 0.3040000722562495 1" class="collision"/>
  <geom mesh="LINK_6_collision_198" rgba="0.5939215663878186 0.48779746595946283 0.4107592878600169 1" class="collision"/>
  <geom mesh="LINK_6_collision_199" rgba="0.9721157195689406 0.7715400910471366 0.587051378207184 1" class="collision"/>
  <geom mesh="LINK_6_collision_200" rgba="0.7268101873416127 0.5015358844056905 0.4830670977356948 1" class="collision"/>
  <geom mesh="LINK_6_collision_201" rgba="0.059158894047070976 0.18417086322809972 0.2631327349889293 1" class="collision"/>
  <geom mesh="LINK_6_collision_202" rgba="0.3518329771633669 0.8998310486388729 0.054927956548298185 1" class="collision"/>
  <geom mesh="LINK_6_collision_203" rgba="0.08058653268387916 0.4785522178706709 0.1919256782161708 1" class="collision"/>
  <geom mesh="LINK_6_collision_204" rgba="0.2965834202836293 0.7743168774725269 0.1045516566779977 1" class="collision"/>
  <geom mesh="LINK_6_collision_205" rgba="0.46570638990930147 0.28180943144789483 0.7428888049196711 1" class="collision"/>
  <geom mesh="LINK_6_collision_206" rgba="0.5343264993787917 0.09486778673052354 0.1576875465495462 1" class="collision"/>
  <geom mesh="LINK_6_collision_207" rgba="0.7468310099533592 0.9554626567473491 0.2040293113484397 1" class="collision"/>
  <geom mesh="LINK_6_collision_208" rgba="0.8185152625324571 0.5178989500057537 0.621451863396046 1" class="collision"/>
  <geom mesh="LINK_6_collision_209" rgba="0.7131108148496638 0.8239036299185598 0.7714123427132797 1" class="collision"/>
  <geom mesh="LINK_6_collision_210" rgba="0.8440680615777655 0.5707616125817724 0.007060663002542267 1" class="collision"/>
  <geom mesh="LINK_6_collision_211" rgba="0.46747360172297603 0.8390811315022324 0.8786697250450142 1" class="collision"/>
  <geom mesh="LINK_6_collision_212" rgba="0.44475357068472465 0.13363806085784646 0.8094640906602205 1" class="collision"/>
  <geom mesh="LINK_6_collision_213" rgba="0.0694613307525489 0.07988654436218001 0.7032599634944134 1" class="collision"/>
  <geom mesh="LINK_6_collision_214" rgba="0.2157672133920706 0.04221304681841942 0.6282990448232342 1" class="collision"/>
  <geom mesh="LINK_6_collision_215" rgba="0.5974155701440015 0.4924744369959171 0.0856576409801676 1" class="collision"/>
  <geom mesh="LINK_6_collision_216" rgba="0.8637026490550505 0.006117589011502722 0.7805063439531089 1" class="collision"/>
  <geom mesh="LINK_6_collision_217" rgba="0.034107778333506866 0.5241297073829125 0.4322060168377835 1" class="collision"/>
  <geom mesh="LINK_6_collision_218" rgba="0.27900119326633677 0.9353381859668557 0.39903286611441113 1" class="collision"/>
  <geom mesh="LINK_6_collision_219" rgba="0.7461719638838039 0.4012094978302171 0.9736327850806823 1" class="collision"/>
  <geom mesh="LINK_6_collision_220" rgba="0.5551940377592391 0.11280643102718468 0.3427455976376321 1" class="collision"/>
                  <geom size="0.155 0.0675" pos="0 0 0.0075" class="in-model-collision" />
                  <body name="NECK_0" pos="0.022 0 0.120073">
                    <inertial pos="0 0 0" mass="0" />
                    <geom material="254,254,255" mesh="NECK_0" class="visual"/>
  <geom mesh="NECK_0_hull" class="collision"/>
                  </body>
                  <body name="link_right_arm_0" pos="0 -0.22 0.0800735">
                    <inertial pos="-0.00316662 0.0343718 -3e-07" quat="0.536676 0.553304 0.439546 0.461122" mass="1.26164" diaginertia="0.00433912 0.00432154 0.00223129" />
                    <joint name="right_arm_0" pos="0 0 0" axis="0 0.939693 -0.34202" limited="true" range="-3.14159 3.14159" />
                    <geom material="10,10,10" mesh="LINK_7" class="visual" />
  <geom mesh="LINK_7_collision_0" rgba="0.41569605536964827 0.6399832581329759 0.39677211356933384 1" class="collision" />
  <geom mesh="LINK_7_collision_1" rgba="0.16894206372683096 0.2441350070006314 0.9161085377226984 1" class="collision" />
  <geom mesh="LINK_7_collision_2" rgba="0.47860917976864603 0.15610975936389104 0.3196086432886125 1" class="collision" />
  <geom mesh="LINK_7_collision_3" rgba="0.42267861383987815 0.9953811704275082 0.6221676576336242 1" class="collision" />
  <geom mesh="LINK_7_collision_4" rgba="0.7468140837107738 0.8920919003831271 0.24556263407204393 1" class="collision" />
  <geom mesh="LINK_7_collision_5" rgba="0.6081288166384249 0.8919455418544142 0.5897440325242388 1" class="collision" />
  <geom mesh="LINK_7_collision_6" rgba="0.8863762567204904 0.19569896148798316 0.38687680660400625 1" class="collision" />
  <geom mesh="LINK_7_collision_7" rgba="0.8992218756954781 0.7031402285489986 0.6363743854380745 1" class="collision" />
  <geom mesh="LINK_7_collision_8" rgba="0.6086310117425036 0.6754192208051457 0.2270826005377128 1" class="collision" />
  <geom mesh="LINK_7_collision_9" rgba="0.12667210711412624 0.19425677010181497 0.4572234124828265 1" class="collision" />
  <geom mesh="LINK_7_collision_10" rgba="0.27950830102876034 0.6916155867377162 0.1410069311740314 1" class="collision" />
  <geom mesh="LINK_7_collision_11" rgba="0.4213637918450539 0.8234237260210185 0.4380726078147881 1" class="collision" />
  <geom mesh="LINK_7_collision_12" rgba="0.9903124395857643 0.5375503039437951 0.5070816488261447 1" class="collision" />
  <geom mesh="LINK_7_collision_13" rgba="0.08807946793470223 0.6198811317854944 0.3213613183298676 1" class="collision" />
  <geom mesh="LINK_7_collision_14" rgba="0.8861311298163145 0.3539415412071374 0.6072707657327204 1" class="collision" />
  <geom mesh="LINK_7_collision_15" rgba="0.8167963685006217 0.653372667238061 0.7487400246592607 1" class="collision" />
  <geom mesh="LINK_7_collision_16" rgba="0.7962110912642385 0.8511219692794575 0.9528900751326278 1" class="collision" />
  <geom mesh="LINK_7_collision_17" rgba="0.15539709821141123 0.4900909700350795 0.562113608225905 1" class="collision" />
  <geom mesh="LINK_7_collision_18" rgba="0.7983530562832664 0.35470239827709404 0.03024923150280734 1" class="collision" />
  <geom mesh="LINK_7_collision_19" rgba="0.4225666326911862 0.29799377772417124 0.2889901864431055 1" class="collision" />
                    <geom size="0.075 0.035" pos="-0.015 0.018 -0.008" quat="0.707105 0 0.707108 0" class="in-model-collision" />
                    <body name="link_right_arm_1">
                      <inertial pos="-0.00307855 -0.00124741 -0.0129432" quat="0.691024 -0.061096 -0.016345 0.72006" mass="2.27287" diaginertia="0.00447747 0.0038967 0.00286448" />
                      <joint name="right_arm_1" pos="0 0 0" axis="1 0 0" limited="true" range="-3.14159 0.0174533" />
                      <geom material="10,10,10" mesh="LINK_8" class="visual"/>
  <geom mesh="LINK_8_collision_0" rgba="0.39660264760740205 0.7233466660246582 0.7900901059604064 1" class="collision"/>
  <geom mesh="LINK_8_collision_1" rgba="0.9459772325383906 0.5964193438290687 0.8647398861349386 1" class="collision"/>
  <geom mesh="LINK_8_collision_2" rgba="0.4328421722702772 0.5079486183935179 0.5663782491321822 1" class="collision"/>
  <geom mesh="LINK_8_collision_3" rgba="0.9043398340751755 0.5100190386142617 0.9811436075773542 1" class="collision"/>
  <geom mesh="LINK_8_collision_4" rgba="0.7433825638064482 0.22502468684967858 0.9292804130853533 1" class="collision"/>
  <geom mesh="LINK_8_collision_5" rgba="0.7544145423914059 0.22902545305418254 0.1940169896180134 1" class="collision"/>
  <geom mesh="LINK_8_collision_6" rgba="0.5439336171626229 0.06740624640053039 0.21048468878972437 1" class="collision"/>
  <geom mesh="LINK_8_collision_7" rgba="0.3772431177796718 0.9942084437890326 0.07920648979108524 1" class="collision"/>
  <geom mesh="LINK_8_collision_8" rgba="0.6298468823517579 0.3031685027980673 0.7130210094444049 1" class="collision"/>
  <geom mesh="LINK_8_collision_9" rgba="0.6846723239507557 0.4857820330523015 0.7599383981993725 1" class="collision"/>
  <geom mesh="LINK_8_collision_10" rgba="0.5701202368783973 0.5386320356898834 0.8982606471866657 1" class="collision"/>
  <geom mesh="LINK_8_collision_11" rgba="0.9071794119181037 0.12533702794210233 0.06600929427470803 1" class="collision"/>
  <geom mesh="LINK_8_collision_12" rgba="0.14259661848661753 0.4731397091066578 0.06686556858941117 1" class="collision"/>
  <geom mesh="LINK_8_collision_13" rgba="0.5976872684140735 0.6887312916688259 0.9562227334274543 1" class="collision"/>
                      <geom size="0.05 0.1" pos="0 0 -0.1" class="in-model-collision" />
                      <body name="link_right_arm_2">
                        <inertial pos="0.00115434 -0.00196635 -0.161925" quat="0.998316 -0.0390505 -0.0388849 0.0181103" mass="2.46909" diaginertia="0.0098447 0.00928024 0.00322202" />
                        <joint name="right_arm_2" pos="0 0 0" axis="0 0 1" limited="true" range="-3.14159 3.14159" />
                        <geom mesh="LINK_9_0" material="254,254,255" class="visual"/>
  <geom mesh="LINK_9_1" material="10,10,10" class="visual"/>
  <geom mesh="LINK_9_collision_0" rgba="0.5554794792972142 0.34297013939349374 0.7456421538490735 1" class="collision"/>
  <geom mesh="LINK_9_collision_1" rgba="0.7817053934634133 0.37987759819975253 0.10928998344646323 1" class="collision"/>
  <geom mesh="LINK_9_collision_2" rgba="0.0499902536571315 0.5723911414511437 0.0015948571811515988 1" class="collision"/>
  <geom mesh="LINK_9_collision_3" rgba="0.12905469765176458 0.919905720339141 0.8484924279228585 1" class="collision"/>
  <geom mesh="LINK_9_collision_4" rgba="0.42523643858134674 0.856622429495471 0.15960628841866886 1" class="collision"/>
  <geom mesh="LINK_9_collision_5" rgba="0.9048880796431116 0.04618770941815764 0.1707141369685471 1" class="collision"/>
  <geom mesh="LINK_9_collision_6" rgba="0.06965902791300571 0.8260886933433239 0.4345409236332186 1" class="collision"/>
  <geom mesh="LINK_9_collision_7" rgba="0.1774905194876395 0.1460919445110913 0.8266763075231239 1" class="collision"/>
  <geom mesh="LINK_9_collision_8" rgba="0.3341277126805995 0.030907511875576388 0.13170537216466627 1" class="collision"/>
                        <geom size="0.05 0.04" pos="0.026 0 -0.276" quat="0.707105 0.707108 0 0" class="in-model-collision" />
                        <body name="link_right_arm_3" pos="0.031 0 -0.276">
                          <inertial pos="-0.0160313 -0.00692891 -0.0454981" quat="0.950945 0.0932571 0.100342 0.277377" mass="2.26099" diaginertia="0.0086724 0.00849326 0.00187523" />
                          <joint name="right_arm_3" pos="0 0 0" axis="0 1 0" limited="true" range="-2.61799 0.0174533" />
                          <geom mesh="LINK_10_0" material="254,254,255" class="visual" />
  <geom mesh="LINK_10_1" material="10,10,10" class="visual" />
  <geom mesh="LINK_10_collision_0" rgba="0.16078803971418276 0.7854034949055694 0.6202643992811117 1" class="collision" />
  <geom mesh="LINK_10_collision_1" rgba="0.6880902856110903 0.5047204901106406 0.32305448695002326 1" class="collision" />
  <geom mesh="LINK_10_collision_2" rgba="0.12923665628677417 0.6244253411426821 0.7981416759151146 1" class="collision" />
  <geom mesh="LINK_10_collision_3" rgba="0.5683658993681793 0.9470718144713438 0.7317439760378871 1" class="collision" />
                          <geom size="0.04 0.0575" pos="-0.031 0 -0.1075" class="in-model-collision" />
                          <body name="link_right_arm_4" pos="-0.031 0 -0.256">
                            <inertial pos="-1.1e-07 -0.0269604 0.0618211" quat="0.686909 -0.167796 0.167796 0.686909" mass="0.425087" diaginertia="0.000885625 0.00082466 0.000266295" />
                            <joint name="right_arm_4" pos="0 0 0" axis="0 0 1" limited="true" range="-6.28319 6.28319" />
                            <geom material="254,254,255" mesh="LINK_11" class="visual" />
  <geom mesh="LINK_11_collision_0" rgba="0.3650433594455934 0.14260814555919976 0.025563781666707697 1" class="collision" />
  <geom mesh="LINK_11_collision_1" rgba="0.14817141408679746 0.06929830813236981 0.27920269834043254 1" class="collision" />
  <geom mesh="LINK_11_collision_2" rgba="0.3083194518976746 0.07525146136484373 0.033372092712836254 1" class="collision" />
  <geom mesh="LINK_11_collision_3" rgba="0.8094592841704364 0.29343898578411887 0.8956217606991858 1" class="collision" />
  <geom mesh="LINK_11_collision_4" rgba="0.04751401479708384 0.6910114911491307 0.8568737606222868 1" class="collision" />
  <geom mesh="LINK_11_collision_5" rgba="0.48143237393754756 0.06660852542754081 0.11148973765767667 1" class="collision" />
  <geom mesh="LINK_11_collision_6" rgba="0.9150148334870353 0.48176096924411027 0.7752454481830191 1" class="collision" />
  <geom mesh="LINK_11_collision_7" rgba="0.006872108318253911 0.24283141221010562 0.9363073369186977 1" class="collision" />
  <geom mesh="LINK_11_collision_8" rgba="0.9600940601374168 0.8456754216266622 0.9246339957391166 1" class="collision" />
  <geom mesh="LINK_11_collision_9" rgba="0.5353543736111613 0.340400187499484 0.8559684740150273 1" class="collision" />
  <geom mesh="LINK_11_collision_10" rgba="0.45575281034520043 0.2926010891181713 0.35940259433054267 1" class="collision" />
  <geom mesh="LINK_11_collision_11" rgba="0.7580107225186881 0.03943158458336726 0.8322280637647608 1" class="collision" />
  <geom mesh="LINK_11_collision_12" rgba="0.3919467542560151 0.7625319421036044 0.5443170286107146 1" class="collision" />
  <geom mesh="LINK_11_collision_13" rgba="0.040012335972541724 0.36904281223707824 0.23803220354690435 1" class="collision" />
  <geom mesh="LINK_11_collision_14" rgba="0.32096727694589067 0.20692542037642858 0.455443750025595 1" class="collision" />
  <geom mesh="LINK_11_collision_15" rgba="0.49378792576537145 0.4639959868564586 0.8151817212388759 1" class="collision" />
  <geom mesh="LINK_11_collision_16" rgba="0.3546863696632184 0.851164111976249 0.541197754756914 1" class="collision" />
  <geom mesh="LINK_11_collision_17" rgba="0.5739167587485502 0.8305507109573846 0.7238356997904114 1" class="collision" />
  <geom mesh="LINK_11_collision_18" rgba="0.03344319167342302 0.45319035854857337 0.38572529424689084 1" class="collision" />
                            <geom size="0.035 0.0475" pos="0 -0.038 0.0175" class="in-model-collision" />
                            <body name="link_right_arm_5">
                              <inertial pos="0.00592642 -0.00537804 -0.02584713" mass="1.60506693" fullinertia="0.00247557 0.00268241 0.00166724 -0.00004984 -0.00009861 0.00021452" />
                              <joint name="right_arm_5" pos="0 0 0" axis="0 1 0" limited="true" range="-1.74533 2.00713" />
                              <geom mesh="LINK_12_0" material="254,254,255" class="visual"/>
  <geom mesh="LINK_12_1" material="10,10,10" class="visual"/>
  <geom mesh="LINK_12_0_hull" class="collision"/>
  <geom mesh="LINK_12_1_hull" class="collision"/>
                              <geom size="0.075 0.026" pos="0 0 -0.024" class="in-model-collision" />
                              <body name="link_right_arm_6">
                                <inertial pos="0.00024951 -0.00019562 -0.10711314" mass="0.42751673" fullinertia="0.00029613 0.00030651 0.00048946 -0.00000186 -0.00000157 0.00000221" />
                                <joint name="right_arm_6" pos="0 0 0" axis="0 0 1" limited="true" range="-2.96706 2.96706" />
                                <geom mesh="LINK_13_0" material="244,244,244" class="visual"/>
  <geom mesh="LINK_13_1" material="69,69,69" class="visual"/>
  <geom mesh="LINK_13_0_hull" class="collision"/>
  <geom mesh="LINK_13_1_hull" class="collision"/>
                                <body name="EE_BODY_R" pos="0 0 -0.1261">
                                  <inertial pos="0.00212703 0.00000615 -0.04287176" mass="0.46704998" fullinertia="0.00032067 0.00059559 0.00052732 0.00002383 -0.00000785 -0.00000007" />
                                  <geom material="70,70,70" mesh="EE_BODY" class="visual"/>
      <geom mesh="EE_BODY_hull" class="collision"/>
                                </body>
                                <body name="ee_finger_r1" pos="0.003 0 -0.2001">
                                  <inertial pos="0.00278346 -3.29e-06 -0.0257011" quat="0.999784 0 0.0208044 0" mass="0.03327" diaginertia="1.23275e-05 1.066e-05 2.22251e-06" />
                                  <joint name="gripper_finger_r1" pos="0 0 0" axis="-1 0 0" type="slide" limited="true" range="-0.05 0" />
                                  <geom mesh="EE_FINGER_0" material="191,191,191" class="visual"/>
      <geom mesh="EE_FINGER_1" material="70,70,70" class="visual"/>
      <geom mesh="EE_FINGER_0_hull" class="collision"/>
      <geom mesh="EE_FINGER_1_hull" class="collision"/>
                                </body>
                                <body name="ee_finger_r2" pos="-0.003 0 -0.2001" quat="4.48966e-11 0 0 1">
                                  <inertial pos="0.00278346 -3.29e-06 -0.0257011" quat="0.999784 0 0.0208044 0" mass="0.03327" diaginertia="1.23275e-05 1.066e-05 2.22251e-06" />
                                  <joint name="gripper_finger_r2" pos="0 0 0" axis="1 0 0" type="slide" limited="true" range="0 0.05" />
                                  <geom mesh="EE_FINGER_0" material="191,191,191" class="visual"/>
      <geom mesh="EE_FINGER_1" material="70,70,70" class="visual"/>
      <geom mesh="EE_FINGER_0_hull" class="collision"/>
      <geom mesh="EE_FINGER_1_hull" class="collision"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                  <body name="link_left_arm_0" pos="0 0.22 0.0800735">
                    <inertial pos="-0.00316662 -0.0343715 2.42e-06" quat="0.441442 0.459281 0.538276 0.551768" mass="1.26164" diaginertia="0.0043391 0.00432158 0.00223133" />
                    <joint name="left_arm_0" pos="0 0 0" axis="0 0.939693 0.34202" limited="true" range="-3.14159 3.14159" />
                    <geom material="10,10,10" mesh="LINK_14" class="visual"/>
  <geom mesh="LINK_14_collision_0" rgba="0.6588961072792826 0.22772338666699987 0.35101186014361885 1" class="collision"/>
  <geom mesh="LINK_14_collision_1" rgba="0.7033238262826839 0.6430421894737188 0.9083715342222004 1" class="collision"/>
  <geom mesh="LINK_14_collision_2" rgba="0.33100794568837455 0.39118904547870104 0.09286075458846255 1" class="collision"/>
  <geom mesh="LINK_14_collision_3" rgba="0.7891669477322876 0.9891161812085455 0.6965970493622313 1" class="collision"/>
  <geom mesh="LINK_14_collision_4" rgba="0.7636015968188081 0.2544818264391896 0.7536558833256755 1" class="collision"/>
  <geom mesh="LINK_14_collision_5" rgba="0.00896134679676952 0.9410499963995486 0.18538977822703206 1" class="collision"/>
  <geom mesh="LINK_14_collision_6" rgba="0.9437483036056155 0.5943917926154658 0.1175127103573278 1" class="collision"/>
  <geom mesh="LINK_14_collision_7" rgba="0.9865188475839277 0.6566329976473484 0.44527914157841875 1" class="collision"/>
  <geom mesh="LINK_14_collision_8" rgba="0.565522804563683 0.8144632960408111 0.9963805286273992 1" class="collision"/>
  <geom mesh="LINK_14_collision_9" rgba="0.387185341242651 0.6114655306382939 0.17119364003036086 1" class="collision"/>
  <geom mesh="LINK_14_collision_10" rgba="0.19581337049680736 0.8654241834331186 0.6485358550208605 1" class="collision"/>
  <geom mesh="LINK_14_collision_11" rgba="0.4069618155184923 0.2530790474663528 0.10940123762485043 1" class="collision"/>
  <geom mesh="LINK_14_collision_12" rgba="0.6006062479770397 0.8328309791950896 0.06444172261135805 1" class="collision"/>
  <geom mesh="LINK_14_collision_13" rgba="0.3066063981698638 0.37753414095108384 0.9658045783645351 1" class="collision"/>
  <geom mesh="LINK_14_collision_14" rgba="0.7229734024683137 0.16757701026531713 0.05160089730113426 1" class="collision"/>
  <geom mesh="LINK_14_collision_15" rgba="0.018608912259078236 0.7143729409493725 0.26988619570163785 1" class="collision"/>
  <geom mesh="LINK_14_collision_16" rgba="0.47253661038962624 0.3779853566140836 0.18632321190761136 1" class="collision"/>
  <geom mesh="LINK_14_collision_17" rgba="0.21838824731292372 0.47145505338870997 0.06997508657124074 1" class="collision"/>
                    <geom size="0.075 0.035" pos="-0.015 -0.018 -0.008" quat="0.707105 0 0.707108 0" class="in-model-collision" />
                    <body name="link_left_arm_1">
                      <inertial pos="-0.0018347 0.00040596 -0.0100873" quat="0.701113 -0.0246572 -0.049881 0.710875" mass="1.88139" diaginertia="0.00355382 0.00296561 0.0022966" />
                      <joint name="left_arm_1" pos="0 0 0" axis="1 0 0" limited="true" range="-0.0174533 3.14159" />
                      <geom material="10,10,10" mesh="LINK_15" class="visual" />
  <geom mesh="LINK_15_collision_0" rgba="0.8068462459829935 0.8475260035981632 0.6364406590597295 1" class="collision" />
  <geom mesh="LINK_15_collision_1" rgba="0.6668022956716025 0.6064945541539314 0.7423958493769895 1" class="collision" />
  <geom mesh="LINK_15_collision_2" rgba="0.535184090110917 0.5567062171531548 0.23187368460476998 1" class="collision" />
  <geom mesh="LINK_15_collision_3" rgba="0.6573405392901293 0.4974845376452802 0.9268823472434676 1" class="collision" />
  <geom mesh="LINK_15_collision_4" rgba="0.46487645139148037 0.8143695392516224 0.4249353523026871 1" class="collision" />
  <geom mesh="LINK_15_collision_5" rgba="0.9661849680945096 0.0546422273376137 0.9743732861466875 1" class="collision" />
  <geom mesh="LINK_15_collision_6" rgba="0.021275859123768615 0.5433509588274179 0.7398864278161436 1" class="collision" />
  <geom mesh="LINK_15_collision_7" rgba="0.453929998367415 0.8977236438308427 0.6035868169348692 1" class="collision" />
  <geom mesh="LINK_15_collision_8" rgba="0.19687268618335962 0.9316450895035986 0.6961951626577576 1" class="collision" />
  <geom mesh="LINK_15_collision_9" rgba="0.47126064788034416 0.6307306300630867 0.9850892716163699 1" class="collision" />
  <geom mesh="LINK_15_collision_10" rgba="0.9204977291818736 0.5907060863424506 0.8149634215997571 1" class="collision" />
  <geom mesh="LINK_15_collision_11" rgba="0.04791921083949868 0.8015137857070689 0.30355313237193726 1" class="collision" />
  <geom mesh="LINK_15_collision_12" rgba="0.4116578834883089 0.38772137872915347 0.8197650450552634 1" class="collision" />
                      <geom size="0.05 0.1" pos="0 0 -0.1" class="in-model-collision" />
                      <body name="link_left_arm_2">
                        <inertial pos="0.00066086 -0.00038583 -0.15743" quat="0.999413 -0.00635373 -0.0335732 -0.00246859" mass="2.35634" diaginertia="0.00845197 0.00802394 0.00293109" />
                        <joint name="left_arm_2" pos="0 0 0" axis="0 0 1" limited="true" range="-3.14159 3.14159" />
                        <geom mesh="LINK_16_0" material="254,254,255" class="visual" />
  <geom mesh="LINK_16_1" material="10,10,10" class="visual" />
  <geom mesh="LINK_16_collision_0" rgba="0.4823724073368798 0.5022872456375693 0.46069492966261627 1" class="collision" />
  <geom mesh="LINK_16_collision_1" rgba="0.010220428600252185 0.7006967622288988 0.7126434004492069 1" class="collision" />
  <geom mesh="LINK_16_collision_2" rgba="0.010642875781216254 0.9898155668594812 0.8274250712242227 1" class="collision" />
  <geom mesh="LINK_16_collision_3" rgba="0.976107034793406 0.17165513480212302 0.18039752609966897 1" class="collision" />
  <geom mesh="LINK_16_collision_4" rgba="0.6302800116865647 0.8176078572321391 0.24508485519100964 1" class="collision" />
  <geom mesh="LINK_16_collision_5" rgba="0.00020072595832421047 0.18359482219663215 0.8784688530056931 1" class="collision" />
  <geom mesh="LINK_16_collision_6" rgba="0.4215172662563974 0.5171342002098795 0.9781532496574273 1" class="collision" />
  <geom mesh="LINK_16_collision_7" rgba="0.5713962200269276 0.05746284489107889 0.2269080098704368 1" class="collision" />
  <geom mesh="LINK_16_collision_8" rgba="0.23250558808429667 0.3299825543824415 0.799821397818602 1" class="collision" />
  <geom mesh="LINK_16_collision_9" rgba="0.27569763432888494 0.27645903190753585 0.16905815258359258 1" class="collision" />
  <geom mesh="LINK_16_collision_10" rgba="0.8848099006632817 0.5295559834036317 0.25923650928639785 1" class="collision" />
  <geom mesh="LINK_16_collision_11" rgba="0.6916384739739914 0.07289875778844601 0.6943886213488413 1" class="collision" />
                        <geom size="0.05 0.04" pos="0.026 0 -0.276" quat="0.707105 0.707108 0 0" class="in-model-collision" />
                        <body name="link_left_arm_3" pos="0.031 0 -0.276">
                          <inertial pos="-0.015653 0.00793126 -0.0499794" quat="0.977098 -0.0897025 0.113811 -0.15582" mass="2.00906" diaginertia="0.00798526 0.00783637 0.00146823" />
                          <joint name="left_arm_3" pos="0 0 0" axis="0 1 0" limited="true" range="-2.61799 0.0174533" />
                          <geom mesh="LINK_17_0" material="254,254,255" class="visual" />
  <geom mesh="LINK_17_1" material="10,10,10" class="visual" />
  <geom mesh="LINK_17_collision_0" rgba="0.04521321822936897 0.8068524424955614 0.7883846811855026 1" class="collision" />
  <geom mesh="LINK_17_collision_1" rgba="0.7787177272422275 0.49701794605048144 0.8737500564664831 1" class="collision" />
  <geom mesh="LINK_17_collision_2" rgba="0.12232395933366935 0.32690323210772665 0.6036384379251845 1" class="collision" />
  <geom mesh="LINK_17_collision_3" rgba="0.03851057131141322 0.08928874787365793 0.4716156929768385 1" class="collision" />
                          <geom size="0.04 0.0575" pos="-0.031 0 -0.1075" class="in-model-collision" />
                          <body name="link_left_arm_4" pos="-0.031 0 -0.256">
                            <inertial pos="1.1e-07 0.0269604 0.0618211" quat="0.686909 0.167796 -0.167796 0.686909" mass="0.425087" diaginertia="0.000885625 0.00082466 0.000266295" />
                            <joint name="left_arm_4" pos="0 0 0" axis="0 0 1" limited="true" range="-6.28319 6.28319" />
                            <geom material="254,254,255" mesh="LINK_18" class="visual" />
  <geom mesh="LINK_18_collision_0" rgba="0.9478846402069938 0.1987008729730071 0.8449403984745043 1" class="collision" />
  <geom mesh="LINK_18_collision_1" rgba="0.22538596338542727 0.7535142683008274 0.9889570697013296 1" class="collision" />
  <geom mesh="LINK_18_collision_2" rgba="0.7370936182130775 0.8156500649516548 0.028178220614564986 1" class="collision" />
  <geom mesh="LINK_18_collision_3" rgba="0.4747634242099782 0.1257289757686637 0.1884189032464365 1" class="collision" />
  <geom mesh="LINK_18_collision_4" rgba="0.31845599074177366 0.9374151863482145 0.3333054024509746 1" class="collision" />
  <geom mesh="LINK_18_collision_5" rgba="0.6406927288444517 0.3446844112646976 0.9324713456312661 1" class="collision" />
  <geom mesh="LINK_18_collision_6" rgba="0.8001201247353111 0.9336739463507634 0.7354075499203127 1" class="collision" />
  <geom mesh="LINK_18_collision_7" rgba="0.6235277241545195 0.8167361343094909 0.028146968801310956 1" class="collision" />
  <geom mesh="LINK_18_collision_8" rgba="0.21142980310946957 0.9879635833995071 0.9088556133389608 1" class="collision" />
  <geom mesh="LINK_18_collision_9" rgba="0.2953575127428456 0.31992685882651173 0.9861243981302803 1" class="collision" />
  <geom mesh="LINK_18_collision_10" rgba="0.2831300322060111 0.4871077205860197 0.3310928818977623 1" class="collision" />
  <geom mesh="LINK_18_collision_11" rgba="0.5077677096371798 0.17623823843309827 0.9128929461594841 1" class="collision" />
  <geom mesh="LINK_18_collision_12" rgba="0.2826136023929412 0.5347009948910152 0.7566196543367554 1" class="collision" />
  <geom mesh="LINK_18_collision_13" rgba="0.24666901280625453 0.5927698751284047 0.29516626728448325 1" class="collision" />
  <geom mesh="LINK_18_collision_14" rgba="0.8500658408633401 0.7540515419537802 0.4992184675634683 1" class="collision" />
  <geom mesh="LINK_18_collision_15" rgba="0.567760111666111 0.999760417520901 0.9392133399451104 1" class="collision" />
  <geom mesh="LINK_18_collision_16" rgba="0.1382507148851857 0.5130222717132179 0.023946346957827602 1" class="collision" />
  <geom mesh="LINK_18_collision_17" rgba="0.27847361462421305 0.1647606120258276 0.5833006999378364 1" class="collision" />
  <geom mesh="LINK_18_collision_18" rgba="0.7301450817853431 0.9562628552168602 0.7613214250354039 1" class="collision" />
  <geom mesh="LINK_18_collision_19" rgba="0.9362467953235633 0.883858132862171 0.5971398653306964 1" class="collision" />
  <geom mesh="LINK_18_collision_20" rgba="0.860822909175029 0.7724258658603471 0.959004956167223 1" class="collision" />
                            <geom size="0.035 0.0475" pos="0 0.038 0.0175" class="in-model-collision" />
                            <body name="link_left_arm_5">
                              <inertial pos="0.00592398 -0.01167056 -0.02584035" mass="1.60424243" fullinertia="0.00247523 0.00268221 0.00166703 -0.00004992 -0.00009867 0.00021464" />
                              <joint name="left_arm_5" pos="0 0 0" axis="0 1 0" limited="true" range="-1.74533 2.00713" />
                              <geom mesh="LINK_19_0" material="254,254,255" class="visual"/>
  <geom mesh="LINK_19_1" material="10,10,10" class="visual"/>
  <geom mesh="LINK_19_0_hull" class="collision"/>
  <geom mesh="LINK_19_1_hull" class="collision"/>
                              <geom size="0.075 0.026" pos="0 0 -0.024" class="in-model-collision" />
                              <body name="link_left_arm_6">
                                <inertial pos="-0.00024951 0.00019562 -0.10711314" mass="0.42751673" fullinertia="0.00029613 0.00030651 0.00048946 -0.00000186 0.00000157 -0.00000221" />
                                <joint name="left_arm_6" pos="0 0 0" axis="0 0 1" limited="true" range="-2.96706 2.96706" />
                                <geom mesh="LINK_20_0" material="244,244,244" class="visual"/>
  <geom mesh="LINK_20_1" material="69,69,69" class="visual"/>
  <geom mesh="LINK_20_0_hull" class="collision"/>
  <geom mesh="LINK_20_1_hull" class="collision"/>
                                <body name="EE_BODY_L" pos="0 0 -0.1261">
                                  <inertial pos="0.00212703 0.00000615 -0.04287176" mass="0.46704998" fullinertia="0.00032067 0.00059559 0.00052732 0.00002383 -0.00000785 -0.00000007" />
                                  <geom material="70,70,70" mesh="EE_BODY" class="visual"/>
      <geom mesh="EE_BODY_hull" class="collision"/>
                                </body>
                                <body name="ee_finger_l1" pos="0.003 0 -0.2001">
                                  <inertial pos="0.00278346 -3.29e-06 -0.0257011" quat="0.999784 0 0.0208044 0" mass="0.03327" diaginertia="1.23275e-05 1.066e-05 2.22251e-06" />
                                  <joint name="gripper_finger_l1" pos="0 0 0" axis="-1 0 0" type="slide" limited="true" range="-0.05 0" />
                                  <geom mesh="EE_FINGER_0" material="191,191,191" class="visual"/>
      <geom mesh="EE_FINGER_1" material="70,70,70" class="visual"/>
      <geom mesh="EE_FINGER_0_hull" class="collision"/>
      <geom mesh="EE_FINGER_1_hull" class="collision"/>
                                </body>
                                <body name="ee_finger_l2" pos="-0.003 0 -0.2001" quat="0 0 0 1">
                                  <inertial pos="0.00278346 -3.29e-06 -0.0257011" quat="0.999784 0 0.0208044 0" mass="0.03327" diaginertia="1.23275e-05 1.066e-05 2.22251e-06" />
                                  <joint name="gripper_finger_l2" pos="0 0 0" axis="1 0 0" type="slide" limited="true" range="0 0.05" />
                                  <geom mesh="EE_FINGER_0" material="191,191,191" class="visual"/>
      <geom mesh="EE_FINGER_1" material="70,70,70" class="visual"/>
      <geom mesh="EE_FINGER_0_hull" class="collision"/>
      <geom mesh="EE_FINGER_1_hull" class="collision"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                  <body name="link_head_1" pos="0.022 0 0.200073">
                    <inertial pos="-0.00041643 0.00593524 -0.00289916" quat="0.686943 0.726608 -0.0122145 -4.20643e-05" mass="0.704765" diaginertia="0.000662227 0.000593368 0.000359954" />
                    <joint name="head_0" pos="0 0 0" axis="0 0 1" limited="true" range="-1.57 1.57" />
                    <geom material="254,254,255" mesh="NECK_1" class="visual"/>
  <geom mesh="NECK_1_hull" class="collision"/>
                    <body name="link_head_2">
                      <inertial pos="0.0531532 0.00547509 0.0591391" quat="0.221288 0.46561 -0.261859 0.815885" mass="0.952627" diaginertia="0.00173533 0.00136285 0.000633984" />
                      <joint name="head_1" pos="0 0 0" axis="0 1 0" limited="true" range="-1.57 1.57" />
                      <geom mesh="NECK_2_0" material="254,254,255" class="visual"/>
  <geom mesh="NECK_2_1" material="69,69,69" class="visual"/>
  <geom mesh="NECK_2_0_hull" class="collision"/>
  <geom mesh="NECK_2_1_hull" class="collision"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="right_finger" joint1="gripper_finger_r1" joint2="gripper_finger_r2" polycoef="0 -1 0 0 0" />
    <joint name="left_finger" joint1="gripper_finger_l1" joint2="gripper_finger_l2" polycoef="0 -1 0 0 0" />
  </equality>
</mujoco>