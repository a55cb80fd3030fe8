# The Cyclone DDS configuration every pod mounts at /etc/activesense/cyclonedds/unicast.xml: the
# text of deploy/cyclonedds/unicast.xml, byte for byte (tests/deploy checks it; edit both).
apiVersion: v1
kind: ConfigMap
metadata:
  name: activesense-cyclonedds
  labels:
    app.kubernetes.io/name: activesense
data:
  unicast.xml: |
    <?xml version="1.0" encoding="UTF-8"?>
    <!--
      Cyclone DDS 0.10 configuration for networks without multicast (most Kubernetes CNIs, clouds).
      Every service reads it when given the flag dds-config FILE, after the settings its own flags make
      (the values here win; these Peers add to those of its peers flag). Cyclone expands ${VAR} and ${VAR:-default} from the
      environment, so one file serves Kubernetes (the defaults: the Services' DNS names in the pod's
      own namespace) and other networks (set the variables to addresses).
    -->
    <CycloneDDS>
      <Domain id="any">
        <General>
          <!-- The pod's network; Cyclone would otherwise pick an interface itself. -->
          <Interfaces>
            <NetworkInterface name="${ACTIVESENSE_DDS_INTERFACE:-eth0}"/>
          </Interfaces>
          <!-- Discovery and data go to unicast addresses only. -->
          <AllowMulticast>false</AllowMulticast>
        </General>
        <Discovery>
          <!-- The learners' and the API's participants announce themselves to nobody they do not
               know: every worker names them here, and they find the workers from the workers'
               announcements. A name that does not resolve when the process starts is skipped with a
               warning ("unknown address"), so four learner names serve one to four learners. A
               variable set but empty still takes its default (that is what :- does), so a slot
               cannot be blanked from the environment: point it at an address instead (the API's,
               say). Names resolve once, at start. -->
          <Peers>
            <Peer address="${ACTIVESENSE_DDS_PEER_API:-activesense-api-dds}"/>
            <Peer address="${ACTIVESENSE_DDS_PEER_LEARNER0:-activesense-learner-0.activesense-learner}"/>
            <Peer address="${ACTIVESENSE_DDS_PEER_LEARNER1:-activesense-learner-1.activesense-learner}"/>
            <Peer address="${ACTIVESENSE_DDS_PEER_LEARNER2:-activesense-learner-2.activesense-learner}"/>
            <Peer address="${ACTIVESENSE_DDS_PEER_LEARNER3:-activesense-learner-3.activesense-learner}"/>
          </Peers>
          <!-- Each process takes the lowest free participant index on its address, and discovery
               sends to the ports of the first MaxAutoParticipantIndex indices of every peer: this
               caps the processes per address (per pod with pod networking, per node with
               hostNetwork). -->
          <ParticipantIndex>auto</ParticipantIndex>
          <MaxAutoParticipantIndex>${ACTIVESENSE_DDS_MAX_PARTICIPANTS:-64}</MaxAutoParticipantIndex>
        </Discovery>
      </Domain>
    </CycloneDDS>
