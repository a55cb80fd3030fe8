# The autoscaler's range for a large cluster.
apiVersion: autoscaling/v2
kind: HorizontalPodAutoscaler
metadata:
  name: activesense-worker
spec:
  minReplicas: 50
  maxReplicas: 500
