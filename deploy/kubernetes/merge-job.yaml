# Merges the shards of deploy/kubernetes/render-indexed-job.yaml into
# /work/render.exr (and render.png, render.state).
apiVersion: batch/v1
kind: Job
metadata:
  name: simppm-merge
spec:
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: merge
          image: simppm:latest
          command: ["/bin/sh", "-c", "exec simppm merge /work/shard-*.state --out /work/render.exr"]
          volumeMounts:
            - { name: work, mountPath: /work }
      volumes:
        - name: work
          persistentVolumeClaim: { claimName: simppm-work }
