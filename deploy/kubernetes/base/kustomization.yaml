# The whole cluster: one API, learners, workers and their Cyclone configuration. Plain manifests:
# `kubectl apply -k deploy/kubernetes/base -n NAMESPACE` or `kubectl apply -f` each file. Every
# DNS name in the Cyclone configuration is relative to the pods' own namespace.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - cyclonedds-configmap.yaml
  - api.yaml
  - learner.yaml
  - worker.yaml
images:
  - name: activesense
    newTag: latest
