<?xml version="1.0" encoding="UTF-8"?>
<!-- imucal's Cyclone DDS (0.10) configuration: loopback only. Every test, benchmark and demo of
     the project uses it (the library embeds it; `CYCLONEDDS_URI=file://$PWD/config/cyclonedds-loopback.xml`
     for ddsperf and other Cyclone tools). Real deployments set CYCLONEDDS_URI to their own. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>50</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
