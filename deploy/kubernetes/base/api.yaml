# activesense-api: the system of record. One replica only: it holds an exclusive lock on its SQLite
# database (a second API on the same file refuses to start), and the database lives on a
# ReadWriteOnce volume, so an update stops the old pod before the new one starts (Recreate).
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: activesense-api-db
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
spec:
  accessModes: [ReadWriteOnce]
  resources:
    requests:
      storage: 5Gi
---
apiVersion: apps/v1
kind: Deployment
metadata:
  name: activesense-api
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
spec:
  replicas: 1
  strategy:
    type: Recreate
  selector:
    matchLabels:
      app.kubernetes.io/name: activesense
      app.kubernetes.io/component: api
  template:
    metadata:
      labels:
        app.kubernetes.io/name: activesense
        app.kubernetes.io/component: api
    spec:
      # SIGTERM: the API stops serving and its DDS bridge and exits 0 within a second or two; what
      # it accepted is in the database (a restarted API loses no accepted request, docs/api.md).
      terminationGracePeriodSeconds: 30
      securityContext:
        runAsNonRoot: true
        runAsUser: 10001
        runAsGroup: 10001
        fsGroup: 10001
      containers:
        - name: api
          image: activesense:latest
          command: [activesense-api]
          args:
            - --listen
            - 0.0.0.0:8080
            - --db
            - /var/lib/activesense/results.sqlite
            - --domain
            - "0"
            - --dds-config
            - /etc/activesense/cyclonedds/unicast.xml
            # DDS Security: this role's identity and permissions (deploy/README.md).
            - --dds-security-dir
            - /etc/activesense/dds-security
          ports:
            - name: http
              containerPort: 8080
              protocol: TCP
            # DDS on domain 0, participant index 0 (the pod's only participant).
            - name: dds-discovery
              containerPort: 7410
              protocol: UDP
            - name: dds-data
              containerPort: 7411
              protocol: UDP
          readinessProbe:
            httpGet:
              path: /healthz
              port: http
            periodSeconds: 5
            failureThreshold: 2
          livenessProbe:
            httpGet:
              path: /healthz
              port: http
            initialDelaySeconds: 10
            periodSeconds: 10
            failureThreshold: 6
          # Peak RSS 19 MB through the paper's training and tuning (scripts/run, 21 December 2026).
          resources:
            requests:
              cpu: "1"
              memory: 256Mi
            limits:
              cpu: "2"
              memory: 1Gi
          securityContext:
            allowPrivilegeEscalation: false
            readOnlyRootFilesystem: true
            capabilities:
              drop: [ALL]
          volumeMounts:
            - name: db
              mountPath: /var/lib/activesense
            - name: cyclonedds
              mountPath: /etc/activesense/cyclonedds
              readOnly: true
            - name: dds-security
              mountPath: /etc/activesense/dds-security
              readOnly: true
            # SQLite's temporary files (the root filesystem is read-only).
            - name: tmp
              mountPath: /tmp
      volumes:
        - name: db
          persistentVolumeClaim:
            claimName: activesense-api-db
        - name: tmp
          emptyDir: {}
        - name: cyclonedds
          configMap:
            name: activesense-cyclonedds
        # scripts/make-certs CERTS; kubectl create secret generic activesense-dds-api \
        #   --from-file=CERTS/api   (one Secret per role; the key stays in it)
        - name: dds-security
          secret:
            secretName: activesense-dds-api
            # Readable by the pod's group (fsGroup) only.
            defaultMode: 0440
---
# The REST API and the dashboard for clients (activesense submit, the browser, policy pull).
apiVersion: v1
kind: Service
metadata:
  name: activesense-api
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
spec:
  selector:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
  ports:
    - name: http
      port: 8080
      targetPort: http
      protocol: TCP
---
# The API's pod address for DDS: headless, so the name resolves to the pod itself (DDS cannot go
# through a Service's virtual IP), published before the pod is ready so that workers starting at
# the same time find it.
apiVersion: v1
kind: Service
metadata:
  name: activesense-api-dds
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
spec:
  clusterIP: None
  publishNotReadyAddresses: true
  selector:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: api
  ports:
    - name: dds-discovery
      port: 7410
      targetPort: dds-discovery
      protocol: UDP
    - name: dds-data
      port: 7411
      targetPort: dds-data
      protocol: UDP
