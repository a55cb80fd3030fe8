<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS 0.10 configuration for networks without multicast (Kubernetes, most clouds), read
     by every activesense service through CYCLONEDDS_URI=file:///PATH/unicast.xml. The services
     put their own flow-control settings first and this file after them: the interface, multicast
     and peers are this file's (the services then refuse their interface and peer flags). Cyclone
     expands ${VAR}, ${VAR:-default} and ${VAR:?message} in every value, so one file serves every
     host: the environment says which interface and which peers. Proven across network
     namespaces, with multicast dropped by the bridge, by tests/netns/multihost_test.py. -->
<CycloneDDS>
  <Domain id="any">
    <General>
      <!-- The interface to bind and announce. Without it Cyclone picks one by itself (the first
           multicast-capable one), which on a host with several is often the wrong one. -->
      <Interfaces>
        <NetworkInterface name="${ACTIVESENSE_DDS_INTERFACE:-eth0}"/>
      </Interfaces>
      <!-- No multicast at all: discovery (SPDP) goes to the peers below by unicast, and data to
           each reader's unicast address. On a network that drops multicast, a participant
           that relies on it finds nobody. -->
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <!-- Each participant on a host takes the lowest free index; its unicast discovery port
           follows from it (7400 + 250 * domain + 10 + 2 * index). A peer is probed on the ports
           of every index up to the maximum, so a host may run at most that many participants
           (processes) that the others can find. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <!-- Raised from Cyclone's 9 for many workers on one node (host networking, or several
           workers in one pod). Each participant probes peers × this many ports every SPDP
           interval, so a pod network (one address per pod, index 0) may set it low. -->
      <MaxAutoParticipantIndex>${ACTIVESENSE_DDS_MAX_PARTICIPANTS:-64}</MaxAutoParticipantIndex>
      <!-- Whom to announce ourselves to: the API and every learner (by Kubernetes DNS name or
           address). Workers need not be listed: a participant that hears from an unknown one
           answers it directly, so a worker that names the API and the learners is found by
           them. One slot per name, because Cyclone
           - resolves a name once, at start, and never again (a name that does not resolve then
             is logged as "add_peer_addresses: NAME: unknown address" and dropped for the
             life of the process; nothing else fails);
           - within one address list "a,b,c" stops at the first name it cannot resolve and drops
             the rest of that list (measured), so separate slots keep one missing learner from
             hiding the others;
           - ignores an empty slot (an unset variable) silently.
           A name resolving to several addresses (a headless Service) gives only one of them:
           name each learner pod (learner-0.learners...). -->
      <Peers>
        <Peer address="${ACTIVESENSE_DDS_PEER_1:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_2:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_3:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_4:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_5:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_6:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_7:-}"/>
        <Peer address="${ACTIVESENSE_DDS_PEER_8:-}"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
