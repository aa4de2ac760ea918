# The api replicas on an NVIDIA GPU: EGL through the NVIDIA container toolkit's driver libraries
# instead of Mesa's llvmpipe (CPU). Needs the NVIDIA driver and nvidia-container-toolkit on the
# host (`docker info | grep -i nvidia`). On top of compose.yaml:
#   docker compose -f docker/compose.yaml -f docker/compose.gpu.yaml up -d
# Check that the GPU renders (GL_RENDERER names it, not llvmpipe):
#   docker compose -f docker/compose.yaml -f docker/compose.gpu.yaml exec api \
#     python -c "from engine.render import context; context.start(); print(context.info())"
services:
  api:
    environment:
      # graphics: the toolkit mounts libEGL_nvidia and its EGL vendor file 10_nvidia.json, which
      # glvnd's libEGL in the image tries before Mesa's 50_mesa.json; compute and utility bring
      # nvidia-smi and the rest. To rule Mesa out entirely (EGL then fails without the GPU):
      #   __EGL_VENDOR_LIBRARY_FILENAMES: /usr/share/glvnd/egl_vendor.d/10_nvidia.json
      # (which GPUs: the reservation below, not NVIDIA_VISIBLE_DEVICES, which would override it)
      NVIDIA_DRIVER_CAPABILITIES: graphics,compute,utility
    deploy:
      # every replica gets the same SIAT_GPUS GPUs; for one GPU per replica, one service per
      # GPU with device_ids (README.md, "The GPU variant"); a replica's workers share its GPU
      replicas: ${SIAT_REPLICAS:-1}
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: ${SIAT_GPUS:-1}
              capabilities: [gpu, graphics, compute, utility]
