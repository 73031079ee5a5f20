// Vision hand pose -> `hand_pose` messages (docs/bridge.md "hand_pose"): the 21 joints with
// Vision's raw names (`VNHLKWRI`, `VNHLKITIP`, ...), normalised, origin bottom-left, in the
// captured image's own (sensor, landscape) orientation, the one the depth map and the
// intrinsics use, so the engine can lift each joint with the depth under it.

import Vision

final class HandPoseSource {
    /// The engine needs no more; Vision costs a few milliseconds a run on the Neural Engine.
    var minInterval_s: TimeInterval = 1.0 / 30.0
    /// Delivered on the main queue.
    var onHandPose: ((HandPoseMessage) -> Void)?

    private let request: VNDetectHumanHandPoseRequest = {
        let r = VNDetectHumanHandPoseRequest()
        // A chest camera guiding one reaching hand.
        r.maximumHandCount = 1
        return r
    }()
    private let queue = DispatchQueue(label: "touvigation.handpose", qos: .userInitiated)
    private var busy = false
    private var lastRunTimestamp_s: TimeInterval = -.infinity

    /// Called on the main queue for every frame; runs at most one request at a time, so the
    /// pixel buffer is held for one Vision run only (ARKit stalls when frames are retained).
    func process(_ pixelBuffer: CVPixelBuffer, frameTimestamp_s: TimeInterval) {
        guard !busy, frameTimestamp_s - lastRunTimestamp_s >= minInterval_s else { return }
        busy = true
        lastRunTimestamp_s = frameTimestamp_s
        queue.async { [weak self] in
            guard let self else { return }
            let message = self.detect(pixelBuffer, frameTimestamp_s: frameTimestamp_s)
            DispatchQueue.main.async {
                self.busy = false
                if let message { self.onHandPose?(message) }
            }
        }
    }

    private func detect(_ pixelBuffer: CVPixelBuffer, frameTimestamp_s: TimeInterval) -> HandPoseMessage? {
        // `.up`: no rotation, so coordinates stay in the sensor orientation of depth and intrinsics.
        let handler = VNImageRequestHandler(cvPixelBuffer: pixelBuffer, orientation: .up, options: [:])
        do {
            try handler.perform([request])
        } catch {
            return nil // a failed run is a frame without a hand; the next frame tries again
        }
        guard let observation = request.results?.first,
              let points = try? observation.recognizedPoints(.all),
              points.count == 21
        else { return nil }
        let joints = points.map { name, point in
            HandJointMessage(
                name: name.rawValue.rawValue,
                x: Float(point.location.x),
                y: Float(point.location.y),
                confidence: point.confidence
            )
        }
        let chirality: String?
        switch observation.chirality {
        case .left: chirality = "left"
        case .right: chirality = "right"
        default: chirality = nil
        }
        return HandPoseMessage(hostTimeS: hostNowS(), frameTimestampS: frameTimestamp_s, chirality: chirality, joints: joints)
    }
}
