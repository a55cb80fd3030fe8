# activesense-worker: stateless episode runners, as many as the cluster has cores for. One episode
# runs on one core (the heartbeat thread is negligible), so each pod asks for one CPU and is capped
# at one: `kubectl scale statefulset/activesense-worker --replicas=N`, or the autoscaler below.
# A StatefulSet for the names, not for storage: each worker has a DDS identity of its own (the
# secure mode authenticates which worker sent a sample), issued for the pod names
# activesense-worker-0, -1, ... that a StatefulSet gives (deploy/README.md). Parallel: pods start
# and stop all at once, as a Deployment's would.
apiVersion: v1
kind: Service
metadata:
  name: activesense-worker
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: worker
spec:
  # Headless: it only names the StatefulSet's pods; nothing connects to workers.
  clusterIP: None
  selector:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: worker
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: activesense-worker
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: worker
spec:
  serviceName: activesense-worker
  podManagementPolicy: Parallel
  replicas: 4
  selector:
    matchLabels:
      app.kubernetes.io/name: activesense
      app.kubernetes.io/component: worker
  template:
    metadata:
      labels:
        app.kubernetes.io/name: activesense
        app.kubernetes.io/component: worker
    spec:
      # SIGTERM: the worker finishes the episode it is running and publishes it, starts no other,
      # waits up to 2 s for the learner to acknowledge what it sent, and exits. It does not hand its
      # other leased episodes back: its heartbeats stop, and after the learner's --worker-timeout-s
      # (3 s) they go to other workers. An episode of the paper's configuration takes under 0.1 s
      # of one core, so 30 s leaves room for slow configurations.
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      initContainers:
        # This pod's identity (named by the pod) out of the Secret of every worker's identity,
        # into memory the worker container reads: the worker container never sees another
        # worker's key. A pod without an identity in the Secret does not start.
        - name: identity
          image: activesense:latest
          command: [/bin/sh, -c]
          args:
            - |
              set -eu
              from=/etc/activesense/dds-workers to=/etc/activesense/dds-security
              for f in cert.pem key.pem permissions.p7s; do
                if [ ! -s "$from/$POD_NAME.$f" ]; then
                  echo "no DDS identity for $POD_NAME in the Secret activesense-dds-workers ($POD_NAME.$f is missing; deploy/README.md)" >&2
                  exit 1
                fi
                rm -f "$to/$f"  # a rerun of this container (a new pod sandbox) finds them 0440
                cp "$from/$POD_NAME.$f" "$to/$f"
              done
              for f in identity_ca.pem permissions_ca.pem governance.p7s; do
                rm -f "$to/$f"
                cp "$from/$f" "$to/$f"
              done
              chmod 0440 "$to"/*
          env:
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          resources:
            requests:
              cpu: 10m
              memory: 16Mi
            limits:
              cpu: 100m
              memory: 32Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: dds-workers
              mountPath: /etc/activesense/dds-workers
              readOnly: true
            - name: dds-security
              mountPath: /etc/activesense/dds-security
      containers:
        - name: worker
          image: activesense:latest
          command: [activesense-worker]
          args:
            - --id
            - $(POD_NAME)
            - --domain
            - "0"
            - --dds-config
            - /etc/activesense/cyclonedds/unicast.xml
            # DDS Security: this worker's own identity and permissions, as the init container
            # left them (deploy/README.md); the worker refuses to start if its --id is not the
            # certificate's.
            - --dds-security-dir
            - /etc/activesense/dds-security
          env:
            # The worker's id in heartbeats, orders and stored episodes: the pod's name, which
            # its certificate names.
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          # Peak RSS 10 MB through the paper's training and tuning (scripts/run, 21 December 2026).
          resources:
            requests:
              cpu: "1"
              memory: 128Mi
            limits:
              cpu: "1"
              memory: 512Mi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: cyclonedds
              mountPath: /etc/activesense/cyclonedds
              readOnly: true
            - name: dds-security
              mountPath: /etc/activesense/dds-security
              readOnly: true
      volumes:
        - name: cyclonedds
          configMap:
            name: activesense-cyclonedds
        # Every worker's identity, flattened as ID.cert.pem, ID.key.pem, ID.permissions.p7s plus
        # the CA and governance files (deploy/README.md). Only the init container mounts it.
        - name: dds-workers
          secret:
            secretName: activesense-dds-workers
            # Readable by the pod's group (fsGroup) only.
            defaultMode: 0440
        # This pod's identity only, in memory (never on the node's disk).
        - name: dds-security
          emptyDir:
            medium: Memory
            sizeLimit: 1Mi
