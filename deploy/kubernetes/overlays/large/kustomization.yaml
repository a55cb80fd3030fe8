# A large cluster: three learners (experiments are spread over them by the API), hundreds of
# workers (the autoscaler between 50 and 500), in the namespace activesense. One learner keeps up
# with some 300 workers (README, "Speed"), so three leave room; the Cyclone configuration names
# four learners, more need more Peer lines there.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: activesense
resources:
  - ../../base
  - worker-autoscaler.yaml
replicas:
  - name: activesense-learner
    count: 3
  - name: activesense-worker
    count: 200
patches:
  - path: autoscaler-range.yaml
    target:
      kind: HorizontalPodAutoscaler
      name: activesense-worker
