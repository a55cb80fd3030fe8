# activesense-learner: one pod per learner, each with a store of its own (its SQLite sample store
# and per-experiment files) on a volume that follows it: a learner restarted or moved to another
# node resumes every experiment it was running from that store. The headless Service gives every
# pod a stable DNS name, activesense-learner-N.activesense-learner, which the Cyclone configuration
# lists as a unicast peer (names for four learners: scaling beyond needs more Peer lines).
apiVersion: v1
kind: Service
metadata:
  name: activesense-learner
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: learner
spec:
  clusterIP: None
  # The names resolve as soon as a pod has an address, before it is ready: Cyclone resolves its
  # peers once, when a process starts.
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: learner
  ports:
    - name: dds-discovery
      port: 7410
      targetPort: dds-discovery
      protocol: UDP
    - name: dds-data
      port: 7411
      targetPort: dds-data
      protocol: UDP
---
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: activesense-learner
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: learner
spec:
  serviceName: activesense-learner
  replicas: 1
  # All learners start at once: none waits for another.
  podManagementPolicy: Parallel
  selector:
    matchLabels:
      app.kubernetes.io/name: activesense
      app.kubernetes.io/component: learner
  template:
    metadata:
      labels:
        app.kubernetes.io/name: activesense
        app.kubernetes.io/component: learner
    spec:
      # SIGTERM: the learner finishes what it is doing (an LSPI solve included: 4.7 s per batch at
      # a million samples in bench_learner_batch), commits its open store transaction and exits;
      # restarted, it rebuilds every running experiment from its store and orders only what the
      # current batch lacks.
      terminationGracePeriodSeconds: 60
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: learner
          image: activesense:latest
          command: [activesense-learner]
          args:
            - --id
            - $(POD_NAME)
            - --state-dir
            - /var/lib/activesense-learner
            - --solver-threads
            - "2"
            - --domain
            - "0"
            - --dds-config
            - /etc/activesense/cyclonedds/unicast.xml
            # DDS Security: this role's identity and permissions (deploy/README.md).
            - --dds-security-dir
            - /etc/activesense/dds-security
          env:
            # The learner's id (claims and heartbeats name it): the pod's stable name.
            - name: POD_NAME
              valueFrom:
                fieldRef:
                  fieldPath: metadata.name
          ports:
            - name: dds-discovery
              containerPort: 7410
              protocol: UDP
            - name: dds-data
              containerPort: 7411
              protocol: UDP
          # Peak RSS 42 MB through the paper's training and tuning (scripts/run, 21 December
          # 2026); the room is for experiments with far more samples, which were not measured.
          resources:
            requests:
              cpu: "2"
              memory: 1Gi
            limits:
              cpu: "2"
              memory: 4Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: state
              mountPath: /var/lib/activesense-learner
            - name: cyclonedds
              mountPath: /etc/activesense/cyclonedds
              readOnly: true
            - name: dds-security
              mountPath: /etc/activesense/dds-security
              readOnly: true
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: cyclonedds
          configMap:
            name: activesense-cyclonedds
        # scripts/make-certs CERTS; kubectl create secret generic activesense-dds-learner \
        #   --from-file=CERTS/learner   (one Secret per role; the key stays in it)
        - name: dds-security
          secret:
            secretName: activesense-dds-learner
            # Readable by the pod's group (fsGroup) only.
            defaultMode: 0440
        - name: tmp
          emptyDir: {}
  volumeClaimTemplates:
    - metadata:
        name: state
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests:
            storage: 20Gi
