# An auvswarm sweep as a Kubernetes Indexed Job: pod K of N (JOB_COMPLETION_INDEX of
# AUVSWARM_SHARDS) runs the runs with index ≡ K (mod N) into one directory on a shared
# claim; a second Job merges them into the outputs of one unsharded run (runs.csv,
# report.md, report.json in /data/sweep). The merge starts when the indexed Job completes:
#
#   kubectl apply -f sweep-job.yaml -l app.kubernetes.io/component!=merge
#   kubectl wait --for=condition=complete --timeout=24h job/auvswarm-sweep
#   kubectl apply -f sweep-job.yaml -l app.kubernetes.io/component=merge
#   kubectl wait --for=condition=complete --timeout=1h job/auvswarm-sweep-merge
#
# The image is the project's Dockerfile's (`docker build -t auvswarm .`, pushed where the
# cluster pulls from; its entrypoint is the auvswarm binary, so `args` are its arguments).
# More shards: change `completions` and AUVSWARM_SHARDS together.
apiVersion: v1
kind: ConfigMap
metadata:
  name: auvswarm-sweep-spec
  labels:
    app.kubernetes.io/name: auvswarm
    app.kubernetes.io/component: spec
data:
  # The sweep spec (api/sweeps/README.md); replace it with your own, e.g.
  # kubectl create configmap auvswarm-sweep-spec --from-file=spec.json=api/sweeps/paper-seeds.json
  spec.json: |
    {
      "name": "small",
      "base": {"preset": "paper"},
      "controllers": ["ppfntsmc", "ftitsmc"],
      "seeds": {"from": 1, "count": 3},
      "parameters": [
        {"pointer": "/duration_s", "values": [20]},
        {"pointer": "/current/mu", "range": {"from": 1.5, "to": 3, "count": 2}}
      ]
    }
---
# Every pod writes here at once: the claim must be ReadWriteMany (NFS, CephFS, a cloud
# file store). Finished records stay on it, so a Job run again redoes only missing runs.
apiVersion: v1
kind: PersistentVolumeClaim
metadata:
  name: auvswarm-sweep
  labels:
    app.kubernetes.io/name: auvswarm
    app.kubernetes.io/component: data
spec:
  accessModes: [ReadWriteMany]
  resources:
    requests:
      storage: 1Gi
---
apiVersion: batch/v1
kind: Job
metadata:
  name: auvswarm-sweep
  labels:
    app.kubernetes.io/name: auvswarm
    app.kubernetes.io/component: sweep
spec:
  completionMode: Indexed
  completions: 4
  parallelism: 4
  # A pod that fails is retried on its own index; exit 2 is a bad spec or a directory of
  # another spec, which no retry mends.
  backoffLimitPerIndex: 2
  podFailurePolicy:
    rules:
      - action: FailJob
        onExitCodes:
          containerName: sweep
          operator: In
          values: [2]
  template:
    metadata:
      labels:
        app.kubernetes.io/name: auvswarm
        app.kubernetes.io/component: sweep
    spec:
      restartPolicy: Never
      securityContext:
        # The image's user (distroless nonroot); fsGroup makes the claim writable to it.
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      containers:
        - name: sweep
          image: auvswarm:latest
          imagePullPolicy: IfNotPresent
          # Shards share one directory: each record is its own file, written atomically.
          args: [sweep, run, /spec/spec.json, --out, /data/shards, --jobs, "2"]
          env:
            # The Job sets JOB_COMPLETION_INDEX itself, not the count: keep this equal to
            # `completions` above.
            - name: AUVSWARM_SHARDS
              value: "4"
          resources:
            requests:
              cpu: "2"
              memory: 128Mi
            limits:
              memory: 512Mi
          volumeMounts:
            - name: spec
              mountPath: /spec
              readOnly: true
            - name: data
              mountPath: /data
      volumes:
        - name: spec
          configMap:
            name: auvswarm-sweep-spec
        - name: data
          persistentVolumeClaim:
            claimName: auvswarm-sweep
---
apiVersion: batch/v1
kind: Job
metadata:
  name: auvswarm-sweep-merge
  labels:
    app.kubernetes.io/name: auvswarm
    app.kubernetes.io/component: merge
spec:
  # A merge that fails names the runs missing (in its log); running it again finds the same.
  backoffLimit: 0
  template:
    metadata:
      labels:
        app.kubernetes.io/name: auvswarm
        app.kubernetes.io/component: merge
    spec:
      restartPolicy: Never
      securityContext:
        runAsNonRoot: true
        runAsUser: 65532
        runAsGroup: 65532
        fsGroup: 65532
      containers:
        - name: merge
          image: auvswarm:latest
          imagePullPolicy: IfNotPresent
          args: [sweep, merge, /data/sweep, /data/shards]
          resources:
            requests:
              cpu: 100m
              memory: 64Mi
            limits:
              memory: 512Mi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: auvswarm-sweep
