// Boot: with ?emulate=quest3 the IWER emulated Meta Quest 3 is installed before three.js sets
// up WebXR (tests and desktop trials); otherwise the browser's own WebXR is used.
const params = new URLSearchParams(location.search);
if (params.get('emulate') === 'quest3') {
  const emulator = await import('./emulate.js');
  window.xrEmulator = emulator;
  window.xrDevice = await emulator.installEmulator(params.has('stereo'));
}
const { App } = await import('./app.js');
window.teleo = new App(params);
