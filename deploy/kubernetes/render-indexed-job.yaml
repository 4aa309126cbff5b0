# A simppm render split by pass ranges over a Kubernetes Indexed Job, then
# merged. Each pod (index i of `completions`) renders its share of
# SIMPPM_PASSES into the shared volume as shard-i.state; the merge Job runs
# after the render Job completes (kubectl wait, see README).
#   kubectl apply -f deploy/kubernetes/render-indexed-job.yaml
#   kubectl wait --for=condition=complete job/simppm-render --timeout=24h
#   kubectl apply -f deploy/kubernetes/merge-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: simppm-render
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimit: 16          # a crashed pod restarts its own pass range
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: render
          image: simppm:latest        # an image with /usr/local/bin/simppm and the scene
          env:
            - name: SIMPPM_PASSES
              value: "1024"
            - name: TASKS
              value: "8"              # = completions
          command: ["/bin/sh", "-c"]
          args:
            - |
              set -eu
              i=$JOB_COMPLETION_INDEX
              per=$(( (SIMPPM_PASSES + TASKS - 1) / TASKS ))
              from=$(( i * per + 1 )); to=$(( (i + 1) * per ))
              [ "$to" -gt "$SIMPPM_PASSES" ] && to=$SIMPPM_PASSES
              [ "$from" -gt "$to" ] && exit 0
              out=/work/shard-$i.exr
              # Resume this shard's own state after a pod restart.
              resume=""; [ -f /work/shard-$i.state ] && resume="--resume /work/shard-$i.state"
              exec simppm render /scene/scene.toml --photons 200000 --passes-from "$from" --passes-to "$to" \
                --out "$out" $resume
          volumeMounts:
            - { name: work, mountPath: /work }
          resources:
            requests: { cpu: "2", memory: 2Gi }
      volumes:
        - name: work
          persistentVolumeClaim: { claimName: simppm-work }   # ReadWriteMany
