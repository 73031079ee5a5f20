// ARKit with LiDAR scene depth -> `frame` messages (docs/bridge.md "frame").
// Poses go out on every ARFrame (60 Hz); depth on every `depthEveryNthFrame`-th frame, through the
// URL scheme (main path) or inline as base64 (fallback, at half that rate).

import ARKit
import simd

enum ARSourceError: Error {
    case lidarUnavailable

    var message: String {
        switch self {
        case .lidarUnavailable: return "This iPhone has no LiDAR depth sensor, which Touvigation needs to measure distances."
        }
    }
}

/// How depth travels to the page (the page may ask to switch with `depth_transport`).
struct DepthTransport {
    var base64 = false
    var format: DepthFormat = .float32
}

/// One frame's depth (and confidence) bytes, laid out as docs/bridge.md "Payload layout" says.
struct DepthPayload {
    let widthPx: Int
    let heightPx: Int
    let format: DepthFormat
    let depth: Data
    let confidence: Data?

    var joined: Data {
        var d = depth
        if let confidence { d.append(confidence) }
        return d
    }
}

final class ARSource: NSObject, ARSessionDelegate {
    let session = ARSession()
    /// Smoothed depth averages a few frames: steadier, a little behind fast motion.
    var useSmoothedDepth = false
    /// 10 Hz at 60 fps: enough for the engine's mapping, light on the URL path.
    var depthEveryNthFrame = 6
    var transport = DepthTransport()

    /// A frame message and, for the URL path, the payload to store under its seq before sending.
    var onFrame: ((FrameMessage, DepthPayload?) -> Void)?
    /// The captured image for Vision (hand pose, detector), with the frame's timestamp.
    var onImage: ((CVPixelBuffer, TimeInterval) -> Void)?
    var onInterruption: ((_ interrupted: Bool) -> Void)?
    var onFailure: ((Error) -> Void)?

    private var seq = 0
    private var frameCount = 0
    /// Intrinsics are scaled to the depth map even on frames that carry none.
    private var depthSize: (width: Int, height: Int)?
    private var configuration: ARWorldTrackingConfiguration?

    static var isSupported: Bool {
        ARWorldTrackingConfiguration.supportsFrameSemantics(.sceneDepth)
    }

    func start() throws {
        guard ARSource.isSupported else { throw ARSourceError.lidarUnavailable }
        let config = ARWorldTrackingConfiguration()
        config.frameSemantics = useSmoothedDepth ? [.smoothedSceneDepth] : [.sceneDepth]
        // +y against gravity, as the engine's world frame; the origin is where the session starts.
        config.worldAlignment = .gravity
        configuration = config
        seq = 0
        frameCount = 0
        session.delegate = self
        session.run(config, options: [.resetTracking, .removeExistingAnchors])
    }

    func pause() {
        session.pause()
    }

    /// Resume without resetting: the world frame (and the engine's map) stays valid.
    func resume() {
        guard let configuration else { return }
        session.run(configuration)
    }

    func stop() {
        session.pause()
        configuration = nil
    }

    // MARK: ARSessionDelegate (delivered on the main queue: `session.delegateQueue` is nil)

    func session(_ session: ARSession, didUpdate frame: ARFrame) {
        frameCount += 1
        let message = makeFrameMessage(frame)
        onFrame?(message.0, message.1)
        onImage?(frame.capturedImage, frame.timestamp)
        // Nothing keeps `frame`: ARKit stalls when ARFrames are retained.
    }

    func sessionWasInterrupted(_ session: ARSession) {
        onInterruption?(true)
    }

    func sessionInterruptionEnded(_ session: ARSession) {
        onInterruption?(false)
    }

    func session(_ session: ARSession, didFailWithError error: Error) {
        onFailure?(error)
    }

    // MARK: Frames

    private func makeFrameMessage(_ frame: ARFrame) -> (FrameMessage, DepthPayload?) {
        let camera = frame.camera
        let sceneDepth = useSmoothedDepth ? frame.smoothedSceneDepth : frame.sceneDepth
        if let map = sceneDepth?.depthMap {
            depthSize = (CVPixelBufferGetWidth(map), CVPixelBufferGetHeight(map))
        }
        let rate = transport.base64 ? depthEveryNthFrame * 2 : depthEveryNthFrame
        let wantsDepth = frameCount % max(1, rate) == 0
        let payload = wantsDepth ? sceneDepth.flatMap { depthPayload($0, format: transport.format) } : nil

        var message = FrameMessage(
            seq: seq,
            hostTimeS: frame.timestamp,
            timestampS: frame.timestamp,
            worldFromCamera: pose(camera.transform),
            intrinsics: intrinsics(camera),
            tracking: tracking(camera.trackingState)
        )
        if let payload {
            var depth = DepthMessage(widthPx: payload.widthPx, heightPx: payload.heightPx, format: payload.format)
            if transport.base64 {
                depth.depthBase64 = payload.depth.base64EncodedString()
                depth.confidenceBase64 = payload.confidence?.base64EncodedString()
            } else {
                depth.url = BridgeProtocol.depthURL(seq: seq)
                depth.confidence = payload.confidence != nil
            }
            message.depth = depth
        }
        seq += 1
        return (message, transport.base64 ? nil : payload)
    }

    private func pose(_ transform: simd_float4x4) -> PoseMessage {
        let q = simd_quaternion(transform)
        let p = transform.columns.3
        return PoseMessage(positionM: [p.x, p.y, p.z], orientationXyzw: [q.imag.x, q.imag.y, q.imag.z, q.real])
    }

    /// ARCamera.intrinsics are for the captured image (1920x1440); scale them to the depth map.
    private func intrinsics(_ camera: ARCamera) -> IntrinsicsMessage {
        let k = camera.intrinsics // column-major: [0][0] fx, [1][1] fy, [2][0] cx, [2][1] cy
        let image = camera.imageResolution
        let width = depthSize?.width ?? Int(image.width)
        let height = depthSize?.height ?? Int(image.height)
        let sx = Float(width) / Float(image.width)
        let sy = Float(height) / Float(image.height)
        return IntrinsicsMessage(fx: k[0][0] * sx, fy: k[1][1] * sy, cx: k[2][0] * sx, cy: k[2][1] * sy, widthPx: width, heightPx: height)
    }

    private func tracking(_ state: ARCamera.TrackingState) -> String {
        switch state {
        case .normal: return "normal"
        case .limited: return "limited"
        case .notAvailable: return "not_available"
        }
    }

    // MARK: Depth bytes

    private func depthPayload(_ depth: ARDepthData, format: DepthFormat) -> DepthPayload? {
        let map = depth.depthMap // kCVPixelFormatType_DepthFloat32, metres
        guard CVPixelBufferGetPixelFormatType(map) == kCVPixelFormatType_DepthFloat32 else { return nil }
        let width = CVPixelBufferGetWidth(map)
        let height = CVPixelBufferGetHeight(map)
        let metres = copyRows(map, bytesPerPixel: 4)
        let bytes: Data
        switch format {
        case .float32:
            bytes = metres // already little-endian Float32 on every iPhone
        case .uint16Mm:
            bytes = millimetres(metres, count: width * height)
        }
        // kCVPixelFormatType_OneComponent8: ARConfidenceLevel 0/1/2 per pixel.
        let confidence = depth.confidenceMap.map { copyRows($0, bytesPerPixel: 1) }
        return DepthPayload(widthPx: width, heightPx: height, format: format, depth: bytes, confidence: confidence)
    }

    /// Rows without CVPixelBuffer's row padding, top row first.
    private func copyRows(_ buffer: CVPixelBuffer, bytesPerPixel: Int) -> Data {
        CVPixelBufferLockBaseAddress(buffer, .readOnly)
        defer { CVPixelBufferUnlockBaseAddress(buffer, .readOnly) }
        guard let base = CVPixelBufferGetBaseAddress(buffer) else { return Data() }
        let width = CVPixelBufferGetWidth(buffer)
        let height = CVPixelBufferGetHeight(buffer)
        let rowBytes = CVPixelBufferGetBytesPerRow(buffer)
        let packedRow = width * bytesPerPixel
        var out = Data(count: packedRow * height)
        out.withUnsafeMutableBytes { (dst: UnsafeMutableRawBufferPointer) in
            guard let dstBase = dst.baseAddress else { return }
            for row in 0..<height {
                memcpy(dstBase + row * packedRow, base + row * rowBytes, packedRow)
            }
        }
        return out
    }

    /// Float32 metres to little-endian UInt16 whole millimetres; holes (0, NaN, negative) are 0.
    private func millimetres(_ metres: Data, count: Int) -> Data {
        var out = Data(count: count * 2)
        metres.withUnsafeBytes { (src: UnsafeRawBufferPointer) in
            out.withUnsafeMutableBytes { (dst: UnsafeMutableRawBufferPointer) in
                let m = src.bindMemory(to: Float32.self)
                let mm = dst.bindMemory(to: UInt16.self)
                for i in 0..<count {
                    let d = m[i]
                    let value: UInt16 = d.isFinite && d > 0 ? UInt16(min(65_535, (d * 1000).rounded())) : 0
                    mm[i] = value.littleEndian
                }
            }
        }
        return out
    }
}
