# An example: more workers while they are busy. A worker with work runs at its full core, an idle
# one near zero, so CPU utilisation tracks the queue. Needs the metrics server.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: activesense-worker
  labels:
    app.kubernetes.io/name: activesense
    app.kubernetes.io/component: worker
spec:
  scaleTargetRef:
    apiVersion: apps/v1
    kind: StatefulSet
    name: activesense-worker
  minReplicas: 2
  maxReplicas: 64
  metrics:
    - type: Resource
      resource:
        name: cpu
        target:
          type: Utilization
          averageUtilization: 70
  behavior:
    # Scaling down ends workers mid-order; their episodes are re-run elsewhere, so go slowly.
    scaleDown:
      stabilizationWindowSeconds: 300
