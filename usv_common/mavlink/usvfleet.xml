<?xml version="1.0"?>
<!-- The usv-formation fleet dialect: common.xml plus the virtual-structure messages.
     Private message ids 40100-40199 (no public dialect uses this block).
     Frame: local tangent plane about the formation origin (GPS_GLOBAL_ORIGIN),
     x north, y east, headings clockwise from north. -->
<mavlink>
  <include>common.xml</include>
  <messages>
    <message id="40100" name="USV_STRUCTURE">
      <description>The virtual structure, broadcast by the ground station once per tick (10 Hz default). Each vessel derives its own structure point from it and the USV_SHAPE of shape_version (eqs. 4-6, 13-14). Its size does not depend on the fleet's.</description>
      <field type="uint64_t" name="time_usec" units="us">Ground-station monotonic clock.</field>
      <field type="uint16_t" name="shape_version">Version of the USV_SHAPE in force.</field>
      <field type="uint8_t" name="mission">Mission state: 0 idle, 1 running, 2 hold, 3 aborted, 4 done.</field>
      <field type="float" name="x" units="m">Reference point, north of the formation origin.</field>
      <field type="float" name="y" units="m">Reference point, east of the formation origin.</field>
      <field type="float" name="vx" units="m/s">Reference velocity, north.</field>
      <field type="float" name="vy" units="m/s">Reference velocity, east.</field>
      <field type="float" name="ax" units="m/s/s">Reference acceleration, north.</field>
      <field type="float" name="ay" units="m/s/s">Reference acceleration, east.</field>
      <field type="float" name="heading" units="rad">Formation heading, clockwise from north.</field>
      <field type="float" name="heading_rate" units="rad/s">Formation turn rate, positive clockwise.</field>
      <field type="float" name="heading_accel" units="rad/s/s">Formation turn acceleration.</field>
      <field type="float" name="scale">Formation scale l (eq. 6).</field>
      <field type="float" name="scale_rate" units="1/s">Rate of change of the scale.</field>
    </message>
    <message id="40101" name="USV_SHAPE">
      <description>One chunk of a formation version: slots (body frame, x ahead, y starboard, at scale 1) and the vessel-to-slot assignment. Sent when the shape or assignment changes, repeated until every vessel acknowledges the version with USV_SHAPE_ACK.</description>
      <field type="uint16_t" name="version">Formation version.</field>
      <field type="uint8_t" name="count">Number of slots (and vessels) in the formation.</field>
      <field type="uint8_t" name="offset">Index of the first slot (and vessel) in this chunk.</field>
      <field type="uint8_t" name="n">Number of slots (and vessels) in this chunk (at most 12).</field>
      <field type="char[16]" name="name">Shape name.</field>
      <field type="float[12]" name="slot_x" units="m">Slot offset + k, ahead of the reference point.</field>
      <field type="float[12]" name="slot_y" units="m">Slot offset + k, to starboard of the reference point.</field>
      <field type="uint8_t[12]" name="assignment">Slot index of vessel offset + k (vessel v has system id v + 1).</field>
    </message>
    <message id="40102" name="USV_SHAPE_ACK">
      <description>A vessel has every chunk of this formation version and the formation origin.</description>
      <field type="uint16_t" name="version">Formation version received complete.</field>
      <field type="uint8_t" name="vessel">Vessel index (system id - 1).</field>
    </message>
    <message id="40103" name="USV_STATE">
      <description>A vessel's state, published by its onboard process (5 Hz default) and forwarded to the other vessels by the ground station, for the repulsion between neighbours and for the record.</description>
      <field type="uint64_t" name="time_usec" units="us">Vessel's monotonic clock.</field>
      <field type="uint16_t" name="shape_version">Formation version the vessel is following.</field>
      <field type="uint16_t" name="health">Health bits: 1 no broadcast, 2 no fix, 4 bad input, 8 no shape, 16 saturated, 32 outside the geofence, 64 operator override (not commanded).</field>
      <field type="uint8_t" name="vessel">Vessel index (system id - 1).</field>
      <field type="uint8_t" name="slot">Slot index followed, 255 if none.</field>
      <field type="float" name="leader_x" units="m">Virtual leader, north.</field>
      <field type="float" name="leader_y" units="m">Virtual leader, east.</field>
      <field type="float" name="leader_vx" units="m/s">Virtual leader velocity, north.</field>
      <field type="float" name="leader_vy" units="m/s">Virtual leader velocity, east.</field>
      <field type="float" name="hull_x" units="m">Hull position, north.</field>
      <field type="float" name="hull_y" units="m">Hull position, east.</field>
      <field type="float" name="yaw" units="rad">Hull heading, clockwise from north.</field>
      <field type="float" name="speed" units="m/s">Hull speed over ground.</field>
      <field type="float" name="target_x" units="m">Structure point, north (NaN if none).</field>
      <field type="float" name="target_y" units="m">Structure point, east (NaN if none).</field>
      <field type="float" name="cmd_speed" units="m/s">Forward speed commanded this tick.</field>
      <field type="float" name="cmd_yaw_rate" units="rad/s">Turn rate commanded this tick, positive clockwise.</field>
      <extensions/>
      <field type="float" name="hull_vx" units="m/s">Hull ground velocity, north (NaN if unknown); differs from speed along yaw under a current.</field>
      <field type="float" name="hull_vy" units="m/s">Hull ground velocity, east (NaN if unknown).</field>
      <field type="float" name="drift_x" units="m/s">Estimated drift of current and wind, north (0 if not estimated).</field>
      <field type="float" name="drift_y" units="m/s">Estimated drift of current and wind, east.</field>
    </message>
    <message id="40110" name="USV_COMMAND">
      <description>An operator's command to the ground station, on its local control link (usv-gs CLI).</description>
      <field type="uint16_t" name="seq">Sequence number, echoed in USV_COMMAND_ACK.</field>
      <field type="uint8_t" name="command">1 status, 2 shape, 3 scale, 4 goto (fleet frame), 5 goto (lat/lon), 6 hold, 7 resume, 8 abort.</field>
      <field type="float" name="param1">scale, or goto north (m).</field>
      <field type="float" name="param2">goto east (m).</field>
      <field type="int32_t" name="lat" units="degE7">goto latitude.</field>
      <field type="int32_t" name="lon" units="degE7">goto longitude.</field>
      <field type="char[16]" name="text">shape name.</field>
    </message>
    <message id="40111" name="USV_COMMAND_ACK">
      <description>The ground station's answer to a USV_COMMAND.</description>
      <field type="uint16_t" name="seq">Sequence number of the command.</field>
      <field type="uint8_t" name="result">0 accepted, 1 refused.</field>
      <field type="char[100]" name="text">What was done, or why it was refused.</field>
    </message>
    <message id="40112" name="USV_MISSION_STATUS">
      <description>The mission as the ground station sees it, sent with each status answer.</description>
      <field type="float" name="time_s" units="s">Mission time (simulated seconds in SITL).</field>
      <field type="float" name="goal_distance" units="m">Reference point to the goal, NaN without a goal.</field>
      <field type="float" name="scale">Formation scale.</field>
      <field type="uint16_t" name="shape_version">Formation version.</field>
      <field type="uint8_t" name="phase">0 waiting, 1 assigning, 2 running, 3 ending.</field>
      <field type="uint8_t" name="mission">Mission state as broadcast.</field>
      <field type="uint8_t" name="vessels">Number of vessels.</field>
      <field type="char[16]" name="shape">Shape name.</field>
    </message>
    <message id="40113" name="USV_VESSEL_LINK">
      <description>One vessel's link as the ground station sees it, sent with each status answer.</description>
      <field type="float" name="age_s" units="s">Time since anything was heard from the vessel.</field>
      <field type="float" name="state_age_s" units="s">Age of the vessel's last USV_STATE (sent with this answer).</field>
      <field type="uint8_t" name="vessel">Vessel index.</field>
      <field type="uint8_t" name="lost">1 if marked lost.</field>
      <field type="uint8_t" name="mode">The vehicle's mode (custom_mode of its heartbeat), 255 unknown.</field>
      <field type="uint8_t" name="armed">1 if the vehicle is armed.</field>
    </message>
  </messages>
</mavlink>
