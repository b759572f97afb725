#!/usr/bin/env bash
# Installs the Debian packages that rendering needs, only those missing.
#   libusb-1.0-0        open3d's native module links it
#   libegl1 libgl1-mesa-dri  MuJoCo offscreen rendering with MUJOCO_GL=egl (the default here)
#   libosmesa6          MUJOCO_GL=osmesa fallback
#   mesa-vulkan-drivers the headless Rerun viewer (screenshots in tests) renders through lavapipe
#   chromium            the JupyterLab browser test (Playwright drives Debian's build; never `playwright install`)
#   poppler-utils       pdftoppm / pdftotext: the report test renders the PDF's pages to PNG and reads their words
set -euo pipefail
pkgs=(libusb-1.0-0 libegl1 libgl1-mesa-dri libosmesa6 mesa-vulkan-drivers chromium poppler-utils)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing Debian packages: ${missing[*]}"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
