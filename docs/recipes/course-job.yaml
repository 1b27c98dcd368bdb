# Kubernetes: the shards as an Indexed Job, pod K runs shard K ($JOB_COMPLETION_INDEX) of
# `completions`, writing to a shared volume; then the merge, in any pod that mounts it:
#   kubectl apply -f docs/recipes/course-job.yaml
#   kubectl wait --for=condition=complete job/rollator-course --timeout=2h
#   (then run docs/recipes/merge.sh with OUT=/data in a pod mounting the claim)
# The image holds the rollator binary on PATH and this repository at /rollator.
apiVersion: batch/v1
kind: Job
metadata:
  name: rollator-course
spec:
  completionMode: Indexed
  completions: 10
  parallelism: 10
  backoffLimit: 10
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: rollator:latest
          workingDir: /rollator
          command: ["sh", "-c", "docs/recipes/course-shard.sh \"$JOB_COMPLETION_INDEX\" 10"]
          env:
            - name: OUT
              value: /data
          resources:
            requests:
              cpu: "1"
              memory: 1Gi
          volumeMounts:
            - name: data
              mountPath: /data
      volumes:
        - name: data
          persistentVolumeClaim:
            claimName: rollator-shards
