# A small cluster (a few nodes): one learner, eight workers, in the namespace activesense.
# `kubectl create namespace activesense && kubectl apply -k deploy/kubernetes/overlays/small`
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: activesense
resources:
  - ../../base
replicas:
  - name: activesense-learner
    count: 1
  - name: activesense-worker
    count: 8
