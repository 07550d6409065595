// Side-by-side helper for benchmarks/visp_parity.py: ViSP's own renderer and photometric servo.
//
//   visp_helper render TEXTURE.pgm W H PX PY U0 V0 HALF_W HALF_H OUT_DIR   < poses
//   visp_helper servo  TEXTURE.pgm W H PX PY U0 V0 HALF_W HALF_H MAX_ITER STOP_SSE < start, desired
//
// Poses are cMo (object in camera) as 12 numbers per line, row-major 3x4. The plane is ViSP's
// photometric scene: z = 0 in the object frame, corners (+-HALF_W, +-HALF_H), texture pixel (0, 0)
// at (-HALF_W, -HALF_H). Rendering: vpImageSimulator with bilinear interpolation on a black
// image. Servo: vpFeatureLuminance (Z = 1 m) at the desired image, Levenberg-Marquardt on the
// desired-image Hessian, gain 30, mu 0.01 then 1e-4 after 90 iterations, vpSimulatorCamera with
// dt 0.04 s and velocities saturated at 1 m/s and 90 deg/s; stop when the sum of squared
// errors <= STOP_SSE (the example's 1e4; 0 runs on) or after MAX_ITER iterations. Prints one
// line per iteration:
//   iter sse tx ty tz tux tuy tuz ms      (cdMc translation in m, theta-u in rad)
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <string>
#include <vector>

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpImage.h>
#include <visp3/core/vpMath.h>
#include <visp3/core/vpThetaUVector.h>
#include <visp3/io/vpImageIo.h>
#include <visp3/robot/vpImageSimulator.h>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureLuminance.h>

namespace {

bool read_pose(vpHomogeneousMatrix &M) {
  double v[12];
  for (double &x : v)
    if (!(std::cin >> x)) return false;
  M.eye();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c) M[r][c] = v[4 * r + c];
  return true;
}

struct Scene {
  vpImage<unsigned char> texture;
  unsigned int width = 0, height = 0;
  vpCameraParameters cam;
  vpImageSimulator sim;

  Scene(char **argv) {
    vpImageIo::read(texture, argv[2]);
    width = std::atoi(argv[3]);
    height = std::atoi(argv[4]);
    cam.initPersProjWithoutDistortion(std::atof(argv[5]), std::atof(argv[6]), std::atof(argv[7]),
                                      std::atof(argv[8]));
    const double hw = std::atof(argv[9]), hh = std::atof(argv[10]);
    vpColVector X[4];
    const double corners[4][2] = {{-hw, -hh}, {hw, -hh}, {hw, hh}, {-hw, hh}};
    for (int i = 0; i < 4; ++i) {
      X[i].resize(3);
      X[i][0] = corners[i][0];
      X[i][1] = corners[i][1];
      X[i][2] = 0.0;
    }
    sim.setInterpolationType(vpImageSimulator::BILINEAR_INTERPOLATION);
    sim.init(texture, X);
  }

  void render(const vpHomogeneousMatrix &cMo, vpImage<unsigned char> &I) {
    I.resize(height, width, 0);
    sim.setCameraPosition(cMo);
    sim.getImage(I, cam);
  }
};

int render(char **argv) {
  Scene scene(argv);
  const std::string out = argv[11];
  vpHomogeneousMatrix cMo;
  vpImage<unsigned char> I;
  for (int k = 0; read_pose(cMo); ++k) {
    scene.render(cMo, I);
    char name[32];
    std::snprintf(name, sizeof name, "/view_%03d.pgm", k);
    vpImageIo::write(I, out + name);
  }
  return 0;
}

int servo(char **argv) {
  Scene scene(argv);
  const int max_iter = std::atoi(argv[11]);
  const double stop_sse = std::atof(argv[12]);
  vpHomogeneousMatrix cMo, cdMo;
  if (!read_pose(cMo) || !read_pose(cdMo)) {
    std::cerr << "servo expects two poses (start cMo, desired cMo) on stdin\n";
    return 2;
  }
  vpImage<unsigned char> I, Id;
  scene.render(cdMo, Id);
  const double Z = 1.0;
  vpFeatureLuminance sI, sId;
  sI.init(scene.height, scene.width, Z);
  sI.setCameraParameters(scene.cam);
  sId.init(scene.height, scene.width, Z);
  sId.setCameraParameters(scene.cam);
  sId.buildFrom(Id);
  vpMatrix Lsd;
  sId.interaction(Lsd);
  const vpMatrix Hsd = Lsd.AtA();
  vpMatrix diagHsd(6, 6);
  for (unsigned int i = 0; i < 6; ++i) diagHsd[i][i] = Hsd[i][i];

  vpSimulatorCamera robot;
  robot.setSamplingTime(0.04);
  robot.setMaxTranslationVelocity(1.0);
  robot.setMaxRotationVelocity(vpMath::rad(90));
  const vpHomogeneousMatrix wMo;  // the object frame is the world
  robot.setPosition(wMo * cMo.inverse());

  double lambda = 30.0, mu = 0.01, sse = 0.0;
  vpColVector error;
  int iter = 0;
  do {
    const auto t0 = std::chrono::steady_clock::now();
    vpHomogeneousMatrix wMc;
    robot.getPosition(wMc);
    cMo = wMc.inverse() * wMo;
    scene.render(cMo, I);
    sI.buildFrom(I);
    sI.error(sId, error);
    sse = error.sumSquare();
    if (iter > 90) mu = 0.0001;
    const vpMatrix H = ((mu * diagHsd) + Hsd).inverseByLU();
    const vpColVector v = -lambda * (H * Lsd.t() * error);
    robot.setVelocity(vpRobot::CAMERA_FRAME, v);
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const vpHomogeneousMatrix cdMc = cdMo * cMo.inverse();
    const vpThetaUVector tu(cdMc);
    std::printf("%d %.6f %.9f %.9f %.9f %.9f %.9f %.9f %.4f\n", iter, sse, cdMc[0][3], cdMc[1][3],
                cdMc[2][3], tu[0], tu[1], tu[2], ms);
    ++iter;
  } while (sse > stop_sse && iter < max_iter);
  return 0;
}

}  // namespace

int main(int argc, char **argv) {
  if (argc == 12 && std::string(argv[1]) == "render") return render(argv);
  if (argc == 13 && std::string(argv[1]) == "servo") return servo(argv);
  std::cerr << "usage: visp_helper render TEXTURE.pgm W H PX PY U0 V0 HALF_W HALF_H OUT_DIR\n"
               "       visp_helper servo TEXTURE.pgm W H PX PY U0 V0 HALF_W HALF_H MAX_ITER "
               "STOP_SSE\n";
  return 2;
}
