// The websocket to webteleop.xr.bridge (protocol: docs/webxr.md). JSON text frames both ways;
// the server also sends binary point-cloud frames ("PC01", uint32 N, float32[3N], uint8[3N]).

const CLOUD_MAGIC = 0x31304350; // "PC01" little-endian

export class Connection {
  constructor(url, handlers) {
    this.url = url;
    this.handlers = handlers; // {message(msg), cloud(points, colours, n), open(), close()}
    this.ws = null;
    this.open = false;
    this.seq = 0;
    this.inFlight = null; // {seq, t} of the pose awaiting its preview
    this.pendingPose = null;
    this.rtts = [];
    this.connect();
  }

  connect() {
    const ws = new WebSocket(this.url);
    ws.binaryType = 'arraybuffer';
    ws.onopen = () => { this.open = true; this.handlers.open?.(); };
    ws.onclose = () => {
      this.open = false;
      this.inFlight = null;
      this.handlers.close?.();
      setTimeout(() => this.connect(), 1000);
    };
    ws.onmessage = (ev) => this.receive(ev.data);
    this.ws = ws;
  }

  send(msg) {
    if (this.open) this.ws.send(JSON.stringify(msg));
  }

  // Gizmo pose (world frame, metres, wxyz): one in flight at a time, the newest waits.
  sendPose(position, wxyz) {
    const msg = { type: 'pose', seq: 0, position, wxyz };
    const now = performance.now();
    if (this.inFlight && now - this.inFlight.t < 500) { this.pendingPose = msg; return; }
    this.pendingPose = null;
    msg.seq = ++this.seq;
    this.inFlight = { seq: msg.seq, t: now };
    this.send(msg);
  }

  receive(data) {
    if (data instanceof ArrayBuffer) {
      const head = new DataView(data, 0, 8);
      if (data.byteLength < 8 || head.getUint32(0, true) !== CLOUD_MAGIC) return;
      const n = head.getUint32(4, true);
      if (data.byteLength < 8 + 15 * n) return;
      this.handlers.cloud?.(new Float32Array(data, 8, 3 * n), new Uint8Array(data, 8 + 12 * n, 3 * n), n);
      return;
    }
    const msg = JSON.parse(data);
    if (msg.type === 'preview' && this.inFlight && msg.seq !== null && msg.seq >= this.inFlight.seq) {
      this.rtts.push(performance.now() - this.inFlight.t);
      if (this.rtts.length > 5000) this.rtts.shift();
      this.inFlight = null;
      if (this.pendingPose) {
        const p = this.pendingPose;
        this.sendPose(p.position, p.wxyz);
      }
    }
    this.handlers.message?.(msg);
  }
}
