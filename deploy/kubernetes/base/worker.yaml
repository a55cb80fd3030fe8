# activesense-worker: stateless episode runners, as many as the cluster has cores for. One episode
# runs on one core (the heartbeat thread is negligible), so each pod asks for one CPU and is capped
# at one: `kubectl scale deployment/activesense-worker --replicas=N`, or the autoscaler below.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: activesense-worker
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: worker
spec:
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
            # DDS Security: this role's identity and permissions (deploy/README.md).
            - --dds-security-dir
            - /etc/activesense/dds-security
          env:
            # The worker's id in heartbeats, orders and stored episodes: the pod's name.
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
        # scripts/make-certs CERTS; kubectl create secret generic activesense-dds-worker \
        #   --from-file=CERTS/worker   (one Secret per role; the key stays in it)
        - name: dds-security
          secret:
            secretName: activesense-dds-worker
            # Readable by the pod's group (fsGroup) only.
            defaultMode: 0440
